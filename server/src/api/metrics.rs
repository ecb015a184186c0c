//! Prometheus metrics of the server (text format at `GET /metrics`): live
//! sessions, tick lateness, skipped ticks, torque-limit hits, watchdog
//! trips, WebSocket connections, recording drops. Counters are updated
//! lock-free by the session loops; encoding happens per scrape.

use prometheus_client::encoding::text::encode;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::registry::Registry;

/// Bucket bounds of the tick-lateness histogram, s: fine below the 5 ms
/// target (so p50/p99 can be read from the buckets), coarse above.
pub const LATENESS_BUCKETS_S: &[f64] = &[
    0.000_05, 0.000_1, 0.000_2, 0.000_3, 0.000_5, 0.000_75, 0.001, 0.001_5, 0.002, 0.003, 0.004,
    0.005, 0.007_5, 0.01, 0.02, 0.033, 0.05, 0.1, 0.25,
];

/// Label set of the watchdog counter: `trip` = stale, paused, …
pub type TripLabels = Vec<(String, String)>;

/// All metrics.
#[derive(Debug)]
pub struct Metrics {
    registry: Registry,
    /// Sessions with a running loop.
    pub sessions_live: Gauge,
    /// Ticks stepped.
    pub ticks: Counter,
    /// Ticks skipped because the loop fell a whole period behind.
    pub ticks_skipped: Counter,
    /// How late each tick started after its deadline, s.
    pub tick_lateness: Histogram,
    /// How late each tick's frame was out (sent to the clients, queued for
    /// the recording) after its deadline, s.
    pub tick_done_lateness: Histogram,
    /// Substeps in which the safety envelope limited the guidance torque.
    pub torque_limit_hits: Counter,
    /// Watchdog trips by kind.
    pub watchdog_trips: Family<TripLabels, Counter>,
    /// Open WebSockets.
    pub ws_connections: Gauge,
    /// Recording messages dropped because the writer fell behind.
    pub recording_dropped: Counter,
    /// Automated trials run.
    pub trials: Counter,
    /// Trials this replica took from the queue.
    pub trials_claimed: Counter,
    /// Trials of silent replicas this replica put back in the queue.
    pub trials_requeued: Counter,
    /// Sessions of silent replicas this replica marked aborted.
    pub sessions_reaped: Counter,
    /// Heartbeats the index refused.
    pub heartbeat_failures: Counter,
    /// WebSockets proxied to the replica that owns their session.
    pub ws_proxied: Counter,
    /// `replica` = this replica's name (value 1), to tell scrapes apart.
    pub replica_info: Family<TripLabels, Gauge>,
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    /// Register everything.
    pub fn new() -> Self {
        let mut registry = Registry::with_prefix("drivecoach");
        let m = Self {
            sessions_live: Gauge::default(),
            ticks: Counter::default(),
            ticks_skipped: Counter::default(),
            tick_lateness: Histogram::new(LATENESS_BUCKETS_S.iter().copied()),
            tick_done_lateness: Histogram::new(LATENESS_BUCKETS_S.iter().copied()),
            torque_limit_hits: Counter::default(),
            watchdog_trips: Family::default(),
            ws_connections: Gauge::default(),
            recording_dropped: Counter::default(),
            trials: Counter::default(),
            trials_claimed: Counter::default(),
            trials_requeued: Counter::default(),
            sessions_reaped: Counter::default(),
            heartbeat_failures: Counter::default(),
            ws_proxied: Counter::default(),
            replica_info: Family::default(),
            registry: Registry::default(),
        };
        registry.register("sessions_live", "Live sessions", m.sessions_live.clone());
        registry.register("ticks", "Control ticks stepped", m.ticks.clone());
        registry.register(
            "ticks_skipped",
            "Control ticks skipped by a loop that fell a period behind",
            m.ticks_skipped.clone(),
        );
        registry.register(
            "tick_lateness_seconds",
            "Delay between a tick's deadline and its start",
            m.tick_lateness.clone(),
        );
        registry.register(
            "tick_done_lateness_seconds",
            "Delay between a tick's deadline and its frame going out",
            m.tick_done_lateness.clone(),
        );
        registry.register(
            "torque_limit_hits",
            "Substeps in which the safety envelope limited guidance torque",
            m.torque_limit_hits.clone(),
        );
        registry.register(
            "watchdog_trips",
            "Driver watchdog trips by kind",
            m.watchdog_trips.clone(),
        );
        registry.register(
            "ws_connections",
            "Open WebSockets",
            m.ws_connections.clone(),
        );
        registry.register(
            "recording_dropped",
            "Recording messages dropped because the writer fell behind",
            m.recording_dropped.clone(),
        );
        registry.register("trials", "Automated trials run", m.trials.clone());
        registry.register(
            "trials_claimed",
            "Automated trials this replica took from the queue",
            m.trials_claimed.clone(),
        );
        registry.register(
            "trials_requeued",
            "Trials of silent replicas put back in the queue by this replica",
            m.trials_requeued.clone(),
        );
        registry.register(
            "sessions_reaped",
            "Sessions of silent replicas marked aborted by this replica",
            m.sessions_reaped.clone(),
        );
        registry.register(
            "heartbeat_failures",
            "Heartbeats the index refused",
            m.heartbeat_failures.clone(),
        );
        registry.register(
            "ws_proxied",
            "WebSockets proxied to the replica that owns their session",
            m.ws_proxied.clone(),
        );
        registry.register(
            "replica",
            "This replica (label `replica`, value 1)",
            m.replica_info.clone(),
        );
        Self { registry, ..m }
    }

    /// Name this replica in the exposition.
    pub fn set_replica(&self, name: &str) {
        self.replica_info
            .get_or_create(&vec![("replica".to_owned(), name.to_owned())])
            .set(1);
    }

    /// Count a watchdog trip.
    pub fn trip(&self, name: &str) {
        self.watchdog_trips
            .get_or_create(&vec![("trip".to_owned(), name.to_owned())])
            .inc();
    }

    /// The text exposition.
    pub fn encode(&self) -> String {
        let mut out = String::with_capacity(4096);
        // Writing into a String cannot fail.
        let _ = encode(&mut out, &self.registry);
        out
    }
}
