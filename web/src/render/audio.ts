//! The drive page's WebAudio graph: it plays the values `lib/sound.ts`
//! computes and decides nothing itself.
//!
//! ```text
//! saw (f₀) ─┐
//! square (f₀/2) ─ low-pass (cutoff) ─ engine gain ─┐
//! noise (looped) ─ band-pass (squeal) ─ tyre gain ─┼─ master ─ analyser ─ speakers
//! cues (one-shot oscillators, noise bursts) ───────┘
//! ```
//!
//! Every continuous change goes through `setTargetAtTime` (a glide, never a
//! step: a step clicks). The context is made only when the page asks, which
//! it does from a user gesture (browsers keep audio from starting without
//! one). The analyser reads back the level that leaves the graph, for the
//! page's test attributes.

import { FADE_OUT_S, GLIDE_S, TYRE_Q, fillWhiteNoise, rms, type Cue, type SoundTargets, type Tone } from '../lib/sound';

/** The looped noise buffer's length, s (long enough that the loop is not heard through the band-pass). */
const NOISE_BUFFER_S = 2;
/** The sawtooth's and the sub-octave square's shares of the engine note. */
const SAW_MIX = 0.6;
const SUB_MIX = 0.4;
/** Exponential ramps cannot reach 0: this is silent. */
const SILENT_GAIN = 1e-4;
/** After the fade to silence, the context is closed this much later, ms. */
const CLOSE_AFTER_MS = 400;
/** Samples the analyser looks at for the output level. */
const ANALYSER_FFT_SIZE = 1024;

type Ctor = typeof AudioContext;

/** The browser's AudioContext constructor, if it has one. */
function audioContextCtor(): Ctor | null {
  const w = window as Window & { webkitAudioContext?: Ctor };
  return window.AudioContext ?? w.webkitAudioContext ?? null;
}

export class AudioOut {
  private readonly master: GainNode;
  private readonly analyser: AnalyserNode;
  private readonly saw: OscillatorNode;
  private readonly sub: OscillatorNode;
  private readonly lowpass: BiquadFilterNode;
  private readonly engineGain: GainNode;
  private readonly noise: AudioBuffer;
  private readonly tyreSource: AudioBufferSourceNode;
  private readonly tyreBand: BiquadFilterNode;
  private readonly tyreGain: GainNode;
  private readonly cueBus: GainNode;
  private readonly scratch: Float32Array<ArrayBuffer>;
  private closed = false;

  /** A running graph set to `initial`, or null when this browser has no WebAudio. */
  static create(initial: SoundTargets): AudioOut | null {
    const C = audioContextCtor();
    if (!C) return null;
    try {
      return new AudioOut(new C({ latencyHint: 'interactive' }), initial);
    } catch {
      return null;
    }
  }

  private constructor(private readonly ctx: AudioContext, t: SoundTargets) {
    const c = ctx;
    this.master = new GainNode(c, { gain: t.master_gain });
    this.analyser = new AnalyserNode(c, { fftSize: ANALYSER_FFT_SIZE });
    this.scratch = new Float32Array(ANALYSER_FFT_SIZE);
    this.master.connect(this.analyser).connect(c.destination);

    this.engineGain = new GainNode(c, { gain: t.engine_gain });
    this.lowpass = new BiquadFilterNode(c, { type: 'lowpass', frequency: t.cutoff_hz, Q: 1 });
    this.saw = new OscillatorNode(c, { type: 'sawtooth', frequency: t.engine_hz });
    this.sub = new OscillatorNode(c, { type: 'square', frequency: t.sub_hz });
    this.saw.connect(new GainNode(c, { gain: SAW_MIX })).connect(this.lowpass);
    this.sub.connect(new GainNode(c, { gain: SUB_MIX })).connect(this.lowpass);
    this.lowpass.connect(this.engineGain).connect(this.master);

    this.noise = new AudioBuffer({ length: Math.round(c.sampleRate * NOISE_BUFFER_S), sampleRate: c.sampleRate, numberOfChannels: 1 });
    fillWhiteNoise(this.noise.getChannelData(0));
    this.tyreSource = new AudioBufferSourceNode(c, { buffer: this.noise, loop: true });
    this.tyreBand = new BiquadFilterNode(c, { type: 'bandpass', frequency: t.tyre_hz, Q: TYRE_Q });
    this.tyreGain = new GainNode(c, { gain: t.tyre_gain });
    this.tyreSource.connect(this.tyreBand).connect(this.tyreGain).connect(this.master);

    this.cueBus = new GainNode(c, { gain: 1 });
    this.cueBus.connect(this.master);

    this.saw.start();
    this.sub.start();
    this.tyreSource.start();
  }

  /** `running`, `suspended` or `closed` (the context's state). */
  get state(): string {
    return this.closed ? 'closed' : this.ctx.state;
  }

  /** Resumes a context the browser suspended (call from a user gesture). */
  resume(): void {
    if (!this.closed && this.ctx.state === 'suspended') this.ctx.resume().catch(() => undefined);
  }

  /** Glides every parameter to the frame's targets; gains going to 0 fade out. */
  apply(t: SoundTargets): void {
    if (this.closed) return;
    const now = this.ctx.currentTime;
    const glide = (p: AudioParam, v: number, tc = GLIDE_S) => p.setTargetAtTime(v, now, tc);
    const gain = (p: AudioParam, v: number) => glide(p, v, v > 0 ? GLIDE_S : FADE_OUT_S);
    glide(this.saw.frequency, t.engine_hz);
    glide(this.sub.frequency, t.sub_hz);
    glide(this.lowpass.frequency, t.cutoff_hz);
    glide(this.tyreBand.frequency, t.tyre_hz);
    gain(this.engineGain.gain, t.engine_gain);
    gain(this.tyreGain.gain, t.tyre_gain);
    gain(this.master.gain, t.master_gain);
  }

  /** Plays a cue now, through the master gain (a mute silences it too). */
  play(cue: Cue): void {
    if (this.closed) return;
    const t0 = this.ctx.currentTime;
    for (const tone of cue.tones) this.tone(tone, t0);
    const n = cue.noise;
    if (n) {
      const src = new AudioBufferSourceNode(this.ctx, { buffer: this.noise });
      const lp = new BiquadFilterNode(this.ctx, { type: 'lowpass', frequency: n.lowpass_hz });
      const g = new GainNode(this.ctx, { gain: 0 });
      const at = t0 + n.start_s;
      g.gain.setValueAtTime(0, at);
      g.gain.linearRampToValueAtTime(n.peak_gain, at + 0.002);
      g.gain.exponentialRampToValueAtTime(SILENT_GAIN, at + n.duration_s);
      src.connect(lp).connect(g).connect(this.cueBus);
      // A different stretch of the buffer each time, so two clicks are not identical.
      src.start(at, Math.random() * (NOISE_BUFFER_S - n.duration_s));
      src.stop(at + n.duration_s + 0.01);
      src.onended = () => g.disconnect();
    }
  }

  /** The level leaving the graph now (RMS of the last samples, 0–1). */
  level(): number {
    if (this.closed) return 0;
    this.analyser.getFloatTimeDomainData(this.scratch);
    return rms(this.scratch);
  }

  /** Fades everything out, then closes the context. */
  close(): void {
    if (this.closed) return;
    this.master.gain.setTargetAtTime(0, this.ctx.currentTime, FADE_OUT_S);
    this.closed = true;
    setTimeout(() => this.ctx.close().catch(() => undefined), CLOSE_AFTER_MS);
  }

  private tone(t: Tone, t0: number): void {
    const at = t0 + t.start_s;
    const end = at + t.duration_s;
    const osc = new OscillatorNode(this.ctx, { type: t.wave, frequency: t.from_hz });
    osc.frequency.setValueAtTime(t.from_hz, at);
    if (t.to_hz !== t.from_hz) osc.frequency.exponentialRampToValueAtTime(t.to_hz, end);
    const g = new GainNode(this.ctx, { gain: 0 });
    g.gain.setValueAtTime(0, at);
    g.gain.linearRampToValueAtTime(t.peak_gain, at + t.attack_s);
    if (t.decay === 'exponential') {
      g.gain.exponentialRampToValueAtTime(SILENT_GAIN, end);
    } else {
      g.gain.setValueAtTime(t.peak_gain, Math.max(at + t.attack_s, end - t.release_s));
      g.gain.linearRampToValueAtTime(0, end);
    }
    osc.connect(g).connect(this.cueBus);
    osc.start(at);
    osc.stop(end + 0.01);
    osc.onended = () => g.disconnect();
  }
}
