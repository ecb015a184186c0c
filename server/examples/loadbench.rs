//! Load benchmark client (not part of the test run; see
//! `scripts/loadbench.sh`): N live trainee sessions on a running server,
//! each driven by its own WebSocket sending input at 30 Hz and reading
//! every frame. Reports the server's tick lateness (p50/p99 from the
//! `drivecoach_tick_lateness_seconds` histogram over the measured window),
//! the server process's CPU and resident memory per session (from /proc),
//! and frames received per session per second.
//!
//! `cargo run --release --example loadbench -- --url http://127.0.0.1:PORT --pid PID --sessions 200 --seconds 30`
//!
//! Several replicas: `--url U1,U2 --pid P1,P2` spreads the sessions over
//! them (session k on replica k mod n) and sums their histograms, CPU and
//! memory.

use std::time::{Duration, Instant};

use futures_util::{SinkExt, StreamExt};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Inputs per lap: 12 s, well before the slalom's finish at this speed.
const LAP_TICKS: u64 = 360;

struct Args {
    urls: Vec<String>,
    pids: Vec<u32>,
    sessions: usize,
    seconds: u64,
    expert: String,
}

fn args() -> Result<Args, BoxError> {
    let mut a = Args {
        urls: Vec::new(),
        pids: Vec::new(),
        sessions: 200,
        seconds: 30,
        expert: "cnn".into(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().ok_or(format!("{k} needs a value"))?;
        match k.as_str() {
            "--url" => a.urls = v.split(',').map(str::to_owned).collect(),
            "--pid" => a.pids = v.split(',').map(str::parse).collect::<Result<_, _>>()?,
            "--sessions" => a.sessions = v.parse()?,
            "--seconds" => a.seconds = v.parse()?,
            "--expert" => a.expert = v,
            _ => return Err(format!("unknown option {k}").into()),
        }
    }
    if a.urls.is_empty() || a.pids.len() != a.urls.len() {
        return Err("--url and --pid are required, as many of each".into());
    }
    Ok(a)
}

/// A one-shot HTTP/1.1 request (Connection: close); returns the body.
async fn http(url: &str, method: &str, path: &str, body: &str) -> Result<String, BoxError> {
    let host = url.trim_start_matches("http://");
    let mut s = TcpStream::connect(host).await?;
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).await?;
    let mut out = String::new();
    s.read_to_string(&mut out).await?;
    let (head, body) = out.split_once("\r\n\r\n").ok_or("no HTTP body")?;
    if !head.starts_with("HTTP/1.1 2") {
        return Err(format!("{method} {path}: {head}").into());
    }
    Ok(body.to_owned())
}

/// Cumulative (le, count) buckets of a lateness histogram (`tick` for a
/// tick's start, `tick_done` for its frame going out; a server without the
/// latter gives none).
async fn lateness(url: &str, name: &str) -> Result<Vec<(f64, f64)>, BoxError> {
    let text = http(url, "GET", "/metrics", "").await?;
    let prefix = format!("drivecoach_{name}_lateness_seconds_bucket{{le=\"");
    let mut buckets = Vec::new();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix(prefix.as_str()) {
            let (le, count) = rest.split_once("\"} ").ok_or("bad bucket line")?;
            let le = if le == "+Inf" {
                f64::INFINITY
            } else {
                le.parse()?
            };
            buckets.push((le, count.trim().parse()?));
        }
    }
    Ok(buckets)
}

/// [`lateness`] summed over every replica.
async fn lateness_all(urls: &[String], name: &str) -> Result<Vec<(f64, f64)>, BoxError> {
    let mut sum: Vec<(f64, f64)> = Vec::new();
    for url in urls {
        let b = lateness(url, name).await?;
        if sum.is_empty() {
            sum = b;
        } else {
            for (s, (_, c)) in sum.iter_mut().zip(b) {
                s.1 += c;
            }
        }
    }
    Ok(sum)
}

/// [`proc_usage`] summed over every replica.
fn usage_all(pids: &[u32]) -> Result<(f64, f64), BoxError> {
    let mut out = (0.0, 0.0);
    for &pid in pids {
        let (cpu, rss) = proc_usage(pid)?;
        out.0 += cpu;
        out.1 += rss;
    }
    Ok(out)
}

/// Quantile by linear interpolation inside the bucket (as PromQL does).
fn quantile(delta: &[(f64, f64)], q: f64) -> f64 {
    let total = delta.last().map_or(0.0, |b| b.1);
    let rank = q * total;
    let mut prev = (0.0, 0.0);
    for &(le, c) in delta {
        if c >= rank {
            if le.is_infinite() {
                return prev.0;
            }
            let span = c - prev.1;
            let f = if span > 0.0 {
                (rank - prev.1) / span
            } else {
                0.0
            };
            return prev.0 + f * (le - prev.0);
        }
        prev = (le, c);
    }
    prev.0
}

/// (user+system CPU seconds, RSS bytes) of a process.
fn proc_usage(pid: u32) -> Result<(f64, f64), BoxError> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat"))?;
    let after = stat.rsplit_once(") ").ok_or("bad stat")?.1;
    let f: Vec<&str> = after.split_whitespace().collect();
    // Fields 14 and 15 of stat (utime, stime) are at 11 and 12 after the name.
    let ticks: f64 =
        f.get(11).ok_or("stat")?.parse::<f64>()? + f.get(12).ok_or("stat")?.parse::<f64>()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status"))?;
    let rss_kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .ok_or("no VmRSS")?
        .parse()?;
    Ok((ticks / 100.0, rss_kb * 1024.0))
}

async fn driver(ws_url: String, stop: Instant) -> Result<u64, BoxError> {
    let (ws, _) = tokio_tungstenite::connect_async(ws_url).await?;
    let (mut tx, mut rx) = ws.split();
    tx.send(Message::text(r#"{"type":"control","command":"start"}"#))
        .await?;
    let reader = tokio::spawn(async move {
        let mut frames = 0u64;
        while let Some(Ok(m)) = rx.next().await {
            if m.is_text() {
                frames += 1;
            }
        }
        frames
    });
    let mut tick = tokio::time::interval(Duration::from_nanos(33_333_333));
    let mut k = 0u64;
    while Instant::now() < stop {
        tick.tick().await;
        let angle = 0.15 * (k as f64 / 30.0).sin();
        let msg =
            format!(r#"{{"type":"input","hand_angle_rad":{angle:.5},"throttle":0.3,"brake":0}}"#);
        tx.send(Message::text(msg)).await?;
        k += 1;
        if k % LAP_TICKS == 0 {
            // Back to the start line before the car reaches the finish
            // (which would end the session), like a trainee's next lap.
            tx.send(Message::text(r#"{"type":"control","command":"reset"}"#))
                .await?;
            tx.send(Message::text(r#"{"type":"control","command":"start"}"#))
                .await?;
        }
    }
    tx.send(Message::text(r#"{"type":"control","command":"finish"}"#))
        .await?;
    Ok(reader.await?)
}

#[tokio::main]
async fn main() -> Result<(), BoxError> {
    let a = args()?;
    let (_, rss_idle) = usage_all(&a.pids)?;
    let warmup = Duration::from_secs(3);
    let start = Instant::now();
    let stop = start + warmup + Duration::from_secs(a.seconds) + Duration::from_secs(2);
    let body = format!(
        r#"{{"mode":"trainee","expert":"{}","speed":{{"kind":"pedals","initial_speed_mps":8}}}}"#,
        a.expert
    );
    let mut tasks = Vec::with_capacity(a.sessions);
    for k in 0..a.sessions {
        let url = &a.urls[k % a.urls.len()];
        let created = http(url, "POST", "/api/sessions", &body).await?;
        let v: serde_json::Value = serde_json::from_str(&created)?;
        let ws = v["ws_url"].as_str().ok_or("no ws_url")?.to_owned();
        tasks.push(tokio::spawn(driver(ws, stop)));
    }
    let created_s = start.elapsed().as_secs_f64();
    tokio::time::sleep(warmup).await;
    let h0 = lateness_all(&a.urls, "tick").await?;
    let d0 = lateness_all(&a.urls, "tick_done").await?;
    let (cpu0, _) = usage_all(&a.pids)?;
    let (own0, _) = proc_usage(std::process::id())?;
    let t0 = Instant::now();
    tokio::time::sleep(Duration::from_secs(a.seconds)).await;
    let h1 = lateness_all(&a.urls, "tick").await?;
    let d1 = lateness_all(&a.urls, "tick_done").await?;
    let (cpu1, rss1) = usage_all(&a.pids)?;
    let (own1, _) = proc_usage(std::process::id())?;
    let dt = t0.elapsed().as_secs_f64();
    let mut frames = 0u64;
    let mut failed = 0usize;
    for t in tasks {
        match t.await {
            Ok(Ok(n)) => frames += n,
            Ok(Err(e)) => {
                if failed == 0 {
                    eprintln!("client failed: {e}");
                }
                failed += 1;
            }
            Err(e) => {
                eprintln!("client panicked: {e}");
                failed += 1;
            }
        }
    }
    let diff = |h1: &[(f64, f64)], h0: &[(f64, f64)]| -> Vec<(f64, f64)> {
        h1.iter()
            .zip(h0)
            .map(|(&(le, c1), &(_, c0))| (le, c1 - c0))
            .collect()
    };
    let delta = diff(&h1, &h0);
    let done = diff(&d1, &d0);
    let n = a.sessions as f64;
    let cpu = (cpu1 - cpu0) / dt;
    let wall = stop.duration_since(start).as_secs_f64();
    println!(
        "sessions {}  expert {}  replicas {}  measured {:.1} s (created in {created_s:.1} s)",
        a.sessions,
        a.expert,
        a.urls.len(),
        dt
    );
    println!(
        "tick lateness  p50 {:.3} ms  p99 {:.3} ms  ({} ticks)",
        1e3 * quantile(&delta, 0.5),
        1e3 * quantile(&delta, 0.99),
        delta.last().map_or(0.0, |b| b.1)
    );
    if !done.is_empty() {
        println!(
            "frame out      p50 {:.3} ms  p99 {:.3} ms  (deadline to the tick's frame sent)",
            1e3 * quantile(&done, 0.5),
            1e3 * quantile(&done, 0.99),
        );
    }
    println!(
        "server CPU  {:.1} % of one core total, {:.3} % per session",
        100.0 * cpu,
        100.0 * cpu / n
    );
    println!(
        "client CPU  {:.1} % of one core (this process, on the same machine)",
        100.0 * (own1 - own0) / dt
    );
    println!(
        "server RSS  {:.1} MiB total, {:.2} MiB idle, {:.3} MiB per session",
        rss1 / 1048576.0,
        rss_idle / 1048576.0,
        (rss1 - rss_idle) / n / 1048576.0
    );
    println!(
        "frames received  {:.1} per session per second; failed clients {failed}",
        frames as f64 / n / wall
    );
    Ok(())
}
