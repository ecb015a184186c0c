// A fake WebHID in the page, for the wheel e2e tests: `navigator.hid` with
// `requestDevice` / `getDevices` / events, and fake `HIDDevice`s (a PID
// wheel and a G29) with their collections, `open`, `sendReport`,
// `sendFeatureReport`, `receiveFeatureReport` (answers PID Block Load, the
// report id first as Chromium returns it) and input reports generated at
// 500 Hz (report timestamps 2 ms apart) from a simulated wheel: inertia and
// damping, turned by the force it receives, or held at a raw axis value by
// the test. Every output and feature report is logged with its time in
// `window.__fakeHid.log`, decoded to a force where it carries one; every
// WebSocket frame the page sends or receives is logged in
// `window.__fakeHid.ws` (the page's clock for both).
//
// `fakeHidScript` runs in the page (page.addInitScript): it must not use
// anything outside its body and its argument.
import { collections, g29Steps, G29, PID_IDS, pidWheelSteps, PID_WHEEL } from '../test/fixtures/hid-descriptors.mjs';

/** The fake devices' descriptions, for `fakeHidScript`'s argument. */
export function fakeDevices() {
  return [
    { key: 'pid', ...PID_WHEEL, collections: collections(pidWheelSteps()), peakNm: 2, rangeDeg: 900, ids: PID_IDS },
    { key: 'g29', ...G29, collections: collections(g29Steps()), peakNm: 2.2, rangeDeg: 900 },
  ];
}

export function fakeHidScript({ devices, choose }) {
  // The simulated rim: J = 0.05 kg·m², B = 0.1 N·m·s/rad (a light wheel, no hand on it).
  const J = 0.05;
  const B = 0.1;
  const STEP_MS = 2;
  const fake = { log: [], ws: [], choose, devices: {}, granted: [] };
  window.__fakeHid = fake;
  // A report is done when the browser says so (a task, not a clamped timer).
  const done = new MessageChannel();
  const waiting = [];
  done.port1.onmessage = () => waiting.shift()?.();
  const completion = () => new Promise((r) => { waiting.push(r); done.port2.postMessage(0); });

  const hidListeners = { connect: new Set(), disconnect: new Set() };
  const hid = {
    async requestDevice({ filters }) {
      const d = fake.devices[fake.choose];
      if (!d) return [];
      const top = d.collections;
      const ok = filters.some((f) => (f.vendorId == null || f.vendorId === d.vendorId) && (f.productId == null || f.productId === d.productId) && (f.usagePage == null || top.some((c) => c.usagePage === f.usagePage && (f.usage == null || c.usage === f.usage))));
      if (!ok) return [];
      if (!fake.granted.includes(d)) fake.granted.push(d);
      return [d];
    },
    async getDevices() {
      return fake.granted.slice();
    },
    addEventListener(type, fn) {
      hidListeners[type]?.add(fn);
    },
    removeEventListener(type, fn) {
      hidListeners[type]?.delete(fn);
    },
  };
  Object.defineProperty(Navigator.prototype, 'hid', { configurable: true, get: () => hid });

  for (const desc of devices) {
    const wheel = { angle: 0, rate: 0, force: 0, held: null, rangeDeg: desc.rangeDeg, playing: desc.key !== 'pid', directionSin: 1, block: 0 };
    const listeners = new Set();
    const X = desc.key === 'pid' ? { min: -32767, max: 32767 } : { min: 0, max: 65535 };
    const half = (X.max - X.min) / 2;
    const rawOf = (angle) => Math.max(X.min, Math.min(X.max, Math.round(X.min + half - (angle / ((wheel.rangeDeg / 2) * (Math.PI / 180))) * half)));
    const angleOf = (raw) => -((raw - (X.min + half)) / half) * (wheel.rangeDeg / 2) * (Math.PI / 180);
    const record = (kind, id, data, extra = {}) => {
      const bytes = Array.from(new Uint8Array(data.buffer ?? data, data.byteOffset ?? 0, data.byteLength));
      const e = { t: performance.now(), dev: desc.key, kind, id, bytes, ...extra };
      fake.log.push(e);
      return bytes;
    };
    const setForce = (f) => {
      wheel.force = f;
      return { force: f };
    };
    const dev = {
      vendorId: desc.vendorId,
      productId: desc.productId,
      productName: desc.productName,
      collections: desc.collections,
      opened: false,
      oninputreport: null,
      async open() {
        this.opened = true;
      },
      async close() {
        this.opened = false;
      },
      sendReport(id, data) {
        const b = Array.from(new Uint8Array(data.buffer ?? data, data.byteOffset ?? 0, data.byteLength));
        let extra = {};
        if (desc.key === 'g29') {
          if (b[0] === 0x11 && b[1] === 0x08) extra = setForce((b[2] - 0x80) / 127);
          else if (b[0] === 0x13) extra = setForce(0);
          else if (b[0] === 0xf8 && b[1] === 0x81) {
            wheel.rangeDeg = b[2] | (b[3] << 8);
            extra = { rangeDeg: wheel.rangeDeg };
          }
        } else {
          const I = desc.ids;
          if (id === I.setConstant) {
            const mag = (b[1] | (b[2] << 8)) << 16 >> 16;
            extra = setForce((mag / 10000) * wheel.directionSin);
          } else if (id === I.setEffect) {
            const dir = b[13] | (b[14] << 8);
            wheel.directionSin = Math.sin((dir / 36000) * 2 * Math.PI);
          } else if (id === I.effectOperation) {
            wheel.playing = b[1] === 1 || b[1] === 2;
          } else if (id === I.deviceControl && (b[0] === 3 || b[0] === 4)) {
            wheel.playing = false;
          }
        }
        record('output', id, data, extra);
        return completion();
      },
      sendFeatureReport(id, data) {
        if (desc.key === 'pid' && id === desc.ids.createNewEffect) wheel.block += 1;
        record('feature', id, data);
        return completion();
      },
      async receiveFeatureReport(id) {
        if (desc.key !== 'pid' || id !== desc.ids.blockLoad) throw new DOMException('no such feature report', 'NotAllowedError');
        // Report id first (as Chromium returns it), block index, status 1 = success, RAM pool available 0x1000.
        return new DataView(new Uint8Array([id, wheel.block, 1, 0x00, 0x10]).buffer);
      },
      addEventListener(type, fn) {
        if (type === 'inputreport') listeners.add(fn);
      },
      removeEventListener(type, fn) {
        if (type === 'inputreport') listeners.delete(fn);
      },
    };
    const emit = (t) => {
      const raw = wheel.held ?? rawOf(wheel.angle);
      let reportId;
      let bytes;
      if (desc.key === 'pid') {
        reportId = desc.ids.input;
        bytes = new Uint8Array([0, raw & 0xff, (raw >> 8) & 0xff]);
      } else {
        reportId = 0;
        bytes = new Uint8Array([0x08, 0, 0, 0, raw & 0xff, (raw >> 8) & 0xff, 0xff, 0xff, 0xff, 0, 0, 0]);
      }
      const ev = { type: 'inputreport', device: dev, reportId, data: new DataView(bytes.buffer), timeStamp: t };
      for (const fn of listeners) fn(ev);
      dev.oninputreport?.(ev);
    };
    let simT = performance.now();
    setInterval(() => {
      const now = performance.now();
      while (simT + STEP_MS <= now) {
        simT += STEP_MS;
        if (!dev.opened) continue;
        if (wheel.held != null) {
          wheel.angle = angleOf(wheel.held);
          wheel.rate = 0;
        } else {
          const torque = wheel.playing ? wheel.force * desc.peakNm : 0;
          wheel.rate += ((torque - B * wheel.rate) / J) * (STEP_MS / 1000);
          wheel.angle += wheel.rate * (STEP_MS / 1000);
        }
        emit(simT);
      }
    }, 1);
    fake.devices[desc.key] = dev;
    dev.wheel = wheel;
    dev.rawOf = rawOf;
    dev.angleOf = angleOf;
  }
  /** Holds the rim at a raw axis value (null lets go). */
  fake.hold = (key, raw) => {
    fake.devices[key].wheel.held = raw;
  };

  // Every WebSocket frame, sent and received, with the page's time.
  const Native = window.WebSocket;
  window.WebSocket = class extends Native {
    constructor(...args) {
      super(...args);
      this.addEventListener('message', (e) => typeof e.data === 'string' && fake.ws.push({ t: performance.now(), dir: 'in', msg: JSON.parse(e.data) }));
      this.addEventListener('close', () => fake.ws.push({ t: performance.now(), dir: 'close' }));
    }
    send(data) {
      try {
        fake.ws.push({ t: performance.now(), dir: 'out', msg: JSON.parse(data) });
      } catch {
        /* not JSON */
      }
      return super.send(data);
    }
  };
}
