//! The paper's Table 2 layer: a `tracing` layer that adds up, per thread, the time spent
//! in each of the fixed stage spans, and the table built from every process's records.
//!
//! Spans are timed from enter to exit on the thread that entered them (the thread's name
//! is MT, ST0 … on rank 0; ranks ≥ 1 run on their main thread, MT). "Other" is the rest of
//! that thread's Main Loop span. On the CUDA backend the worker's SPH stage spans
//! (Intermediate Velocity, Set RHS, Project Velocity) take their time from CUDA events —
//! the GPU time of the stage's kernels ([`span_device_seconds`]) — and their host time,
//! which adds launch overhead and the host side of the halo exchange, is kept as
//! "<stage> (host)"; the difference falls into Other.

use super::stage;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::Mutex;
use std::time::Instant;
use tracing::span::{Attributes, Id};
use tracing_subscriber::layer::Context;
use tracing_subscriber::registry::LookupSpan;

/// The stages of Table 2, in its order (Other last, computed).
pub const STAGES: [&str; 6] = [
    stage::INTERMEDIATE_VELOCITY,
    stage::SET_RHS,
    stage::SYNCHRONISE_PRE_SOLVE,
    stage::SOLVE_PPE,
    stage::SYNCHRONISE_POST_SOLVE,
    stage::PROJECT_VELOCITY,
];
pub const MAIN_LOOP: &str = stage::MAIN_LOOP;

/// Seconds per span name, for one thread.
pub type ThreadTimes = BTreeMap<String, f64>;

static RECORDS: Mutex<BTreeMap<String, ThreadTimes>> = Mutex::new(BTreeMap::new());

/// One span as the Chrome/Perfetto trace format has it (a complete event, "ph": "X").
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TraceEvent {
    pub name: String,
    pub thread: String,
    /// Start, microseconds since the Unix epoch (one clock for every process on a node).
    pub ts: f64,
    pub dur: f64,
}

static EVENTS: Mutex<Option<Vec<TraceEvent>>> = Mutex::new(None);
/// An instant and the wall-clock time at it, in microseconds since the Unix epoch.
static EPOCH: std::sync::OnceLock<(Instant, f64)> = std::sync::OnceLock::new();

/// Start keeping every span as a trace event (`--trace`).
pub fn keep_events() {
    EPOCH.get_or_init(|| {
        let unix = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64() * 1e6);
        (Instant::now(), unix)
    });
    *EVENTS.lock().unwrap_or_else(|e| e.into_inner()) = Some(Vec::new());
}

/// The events kept so far, taking them.
pub fn take_events() -> Vec<TraceEvent> {
    EVENTS
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .as_mut()
        .map(std::mem::take)
        .unwrap_or_default()
}

/// A Chrome/Perfetto trace (JSON) of every rank's events: pid = rank, one tid a thread.
pub fn chrome_trace(per_rank: &[Vec<TraceEvent>]) -> serde_json::Value {
    let mut out = Vec::new();
    for (rank, evs) in per_rank.iter().enumerate() {
        let mut threads: Vec<&str> = evs.iter().map(|e| e.thread.as_str()).collect();
        threads.sort_by_key(|t| thread_order(t));
        threads.dedup();
        for (tid, t) in threads.iter().enumerate() {
            out.push(serde_json::json!({
                "name": "thread_name", "ph": "M", "pid": rank, "tid": tid,
                "args": { "name": format!("Process {rank} {t}") }
            }));
        }
        for e in evs {
            let tid = threads.iter().position(|t| *t == e.thread).unwrap_or(0);
            out.push(serde_json::json!({
                "name": e.name, "ph": "X", "ts": e.ts, "dur": e.dur, "pid": rank, "tid": tid
            }));
        }
    }
    serde_json::json!({ "traceEvents": out, "displayTimeUnit": "ms" })
}

thread_local! {
    static OPEN: RefCell<Vec<(u64, Instant)>> = const { RefCell::new(Vec::new()) };
    /// A device time for the next span to close on this thread.
    static DEVICE: std::cell::Cell<Option<f64>> = const { std::cell::Cell::new(None) };
}

/// Give the span that closes next on this thread a device time (seconds, from CUDA
/// events) in place of its host time; the host time is recorded as "<name> (host)".
pub fn span_device_seconds(seconds: f64) {
    DEVICE.with(|d| d.set(Some(seconds)));
}

/// The layer: install with `tracing_subscriber::registry().with(TimingLayer)`.
pub struct TimingLayer;

struct Name(&'static str);

impl<S> tracing_subscriber::Layer<S> for TimingLayer
where
    S: tracing::Subscriber + for<'a> LookupSpan<'a>,
{
    fn on_new_span(&self, attrs: &Attributes<'_>, id: &Id, ctx: Context<'_, S>) {
        if let Some(span) = ctx.span(id) {
            span.extensions_mut().insert(Name(attrs.metadata().name()));
        }
    }

    fn on_enter(&self, id: &Id, _ctx: Context<'_, S>) {
        OPEN.with(|o| o.borrow_mut().push((id.into_u64(), Instant::now())));
    }

    fn on_exit(&self, id: &Id, ctx: Context<'_, S>) {
        let opened = OPEN.with(|o| {
            let mut o = o.borrow_mut();
            let k = o.iter().rposition(|(i, _)| *i == id.into_u64())?;
            Some(o.remove(k).1)
        });
        let (Some(start), Some(span)) = (opened, ctx.span(id)) else {
            return;
        };
        let Some(name) = span.extensions().get::<Name>().map(|n| n.0) else {
            return;
        };
        let host = start.elapsed().as_secs_f64();
        let t = match DEVICE.with(|d| d.take()) {
            Some(dev) => {
                record(&format!("{name} (host)"), host);
                dev
            }
            None => host,
        };
        record(name, t);
        if let Some(evs) = EVENTS.lock().unwrap_or_else(|e| e.into_inner()).as_mut()
            && let Some(epoch) = EPOCH.get()
        {
            evs.push(TraceEvent {
                name: name.to_string(),
                thread: thread_label(),
                ts: epoch.1
                    + (start.saturating_duration_since(epoch.0).as_secs_f64()
                        - epoch.0.saturating_duration_since(start).as_secs_f64())
                        * 1e6,
                dur: t * 1e6,
            });
        }
    }
}

/// The calling thread as Table 2 names it: MT for a process's main thread, else its
/// name (ST0 …).
pub fn thread_label() -> String {
    match std::thread::current().name() {
        Some("main") => "MT".into(),
        Some(n) => n.into(),
        None => "unnamed".into(),
    }
}

/// Add `seconds` to span `name` of the calling thread.
pub fn record(name: &str, seconds: f64) {
    let thread = thread_label();
    let mut r = RECORDS.lock().unwrap_or_else(|e| e.into_inner());
    *r.entry(thread)
        .or_default()
        .entry(name.to_string())
        .or_default() += seconds;
}

/// This process's records so far, by thread.
pub fn snapshot() -> BTreeMap<String, ThreadTimes> {
    RECORDS.lock().unwrap_or_else(|e| e.into_inner()).clone()
}

/// One column of Table 2.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Column {
    /// "Process 0 MT", "Process 0 ST1", "Process 2 MT", …; on several nodes each led by
    /// its node: "Node 1: Process 2 MT".
    pub thread: String,
    /// The node of the column's process, in a job on several nodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node: Option<usize>,
    pub main_loop_seconds: f64,
    /// Stage → % of this thread's main-loop time; "Other" included.
    pub percent: BTreeMap<String, f64>,
    /// Stage → seconds.
    pub seconds: BTreeMap<String, f64>,
    /// Stage → host seconds of its spans, where the stage was timed on the device.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub host_seconds: BTreeMap<String, f64>,
}

/// The table: columns Process 0 MT, ST0 … ST(N-1), then Process 1 … N-1 MT.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Table {
    pub columns: Vec<Column>,
}

fn thread_order(name: &str) -> (u8, usize) {
    match name {
        "MT" => (0, 0),
        s if s.starts_with("ST") => (1, s[2..].parse().unwrap_or(usize::MAX)),
        _ => (2, 0),
    }
}

/// Build the table from each process's records (index = rank); `node_of` (each rank's
/// node, in a job on several) groups the columns by node.
pub fn table(per_rank: &[BTreeMap<String, ThreadTimes>], node_of: Option<&[usize]>) -> Table {
    let mut columns = Vec::new();
    for (rank, threads) in per_rank.iter().enumerate() {
        let node = node_of.and_then(|n| n.get(rank).copied());
        let mut names: Vec<&String> = threads
            .keys()
            .filter(|t| threads[*t].contains_key(MAIN_LOOP))
            .collect();
        names.sort_by_key(|n| thread_order(n));
        for name in names {
            let t = &threads[name];
            let total = t[MAIN_LOOP];
            let mut seconds = BTreeMap::new();
            let mut host_seconds = BTreeMap::new();
            let mut sum = 0.0;
            for s in STAGES {
                let v = t.get(s).copied().unwrap_or(0.0);
                sum += v;
                seconds.insert(s.to_string(), v);
                if let Some(h) = t.get(&format!("{s} (host)")) {
                    host_seconds.insert(s.to_string(), *h);
                }
            }
            seconds.insert("Other".into(), (total - sum).max(0.0));
            let percent = seconds
                .iter()
                .map(|(k, v)| (k.clone(), if total > 0.0 { 100.0 * v / total } else { 0.0 }))
                .collect();
            columns.push(Column {
                thread: match node {
                    Some(n) => format!("Node {n}: Process {rank} {name}"),
                    None => format!("Process {rank} {name}"),
                },
                node,
                main_loop_seconds: total,
                percent,
                seconds,
                host_seconds,
            });
        }
    }
    Table { columns }
}

/// Table 2 as markdown: the Main Loop in seconds, then each stage as a % of it.
pub fn markdown(t: &Table) -> String {
    use crate::table::Table as Md;
    let threads = t.columns.iter().map(|c| c.thread.clone());
    let mut m = Md::new(std::iter::once(String::new()).chain(threads.clone()));
    m.row(
        std::iter::once("Main Loop (s)".to_string()).chain(
            t.columns
                .iter()
                .map(|c| format!("{:.3}", c.main_loop_seconds)),
        ),
    );
    for stage in STAGES.iter().copied().chain(["Other"]) {
        m.row(
            std::iter::once(format!("{stage} (%)")).chain(
                t.columns
                    .iter()
                    .map(|c| format!("{:.1}", c.percent.get(stage).copied().unwrap_or(0.0))),
            ),
        );
    }
    let mut s = m.render();
    if t.columns.iter().any(|c| !c.host_seconds.is_empty()) {
        s.push_str(
            "\nStages timed on the GPU take their time from CUDA events (the stage's kernels); \
             the host time of the same spans (launches and the host side of the halo \
             exchange) is below, and the difference is in Other.\n\n",
        );
        let mut h = Md::new(std::iter::once("host time (s)".to_string()).chain(threads));
        for stage in STAGES {
            if t.columns
                .iter()
                .all(|c| !c.host_seconds.contains_key(stage))
            {
                continue;
            }
            h.row(
                std::iter::once(stage.to_string()).chain(t.columns.iter().map(|c| {
                    c.host_seconds
                        .get(stage)
                        .map_or("–".to_string(), |x| format!("{x:.3}"))
                })),
            );
        }
        s.push_str(&h.render());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::layer::SubscriberExt;

    /// Spans are charged to the thread that ran them, and each column sums to 100 %.
    #[test]
    fn spans_are_attributed_to_their_thread() {
        let sub = tracing_subscriber::registry().with(TimingLayer);
        let d = tracing::Dispatch::new(sub);
        let run = |name: &'static str, stage: &'static str, ms: u64| {
            let d = d.clone();
            std::thread::Builder::new()
                .name(name.into())
                .spawn(move || {
                    tracing::dispatcher::with_default(&d, || {
                        let _l = tracing::info_span!("Main Loop").entered();
                        let _s = tracing::info_span!("x", stage).entered();
                        drop(_s);
                        match stage {
                            "Set RHS" => {
                                let _s = tracing::info_span!("Set RHS").entered();
                                std::thread::sleep(std::time::Duration::from_millis(ms));
                            }
                            _ => {
                                let _s = tracing::info_span!("Solve PPE").entered();
                                std::thread::sleep(std::time::Duration::from_millis(ms));
                            }
                        }
                        std::thread::sleep(std::time::Duration::from_millis(ms / 4));
                    })
                })
                .unwrap()
                .join()
                .unwrap();
        };
        run("ST7", "Set RHS", 40);
        run("ST8", "Solve PPE", 40);
        let snap = snapshot();
        let a = &snap["ST7"];
        let b = &snap["ST8"];
        assert!(a.get("Set RHS").copied().unwrap_or(0.0) >= 0.04);
        assert!(!a.contains_key("Solve PPE"), "ST7 never solved: {a:?}");
        assert!(b.get("Solve PPE").copied().unwrap_or(0.0) >= 0.04);
        assert!(!b.contains_key("Set RHS"), "ST8 never set a RHS: {b:?}");
        let mut only = BTreeMap::new();
        only.insert("ST7".to_string(), a.clone());
        only.insert("ST8".to_string(), b.clone());
        let t = table(&[only], None);
        assert_eq!(t.columns.len(), 2);
        for c in &t.columns {
            let total: f64 = c.percent.values().sum();
            assert!((total - 100.0).abs() < 1e-9, "{c:?}");
            assert!(
                c.percent["Other"] > 5.0,
                "the sleep after the stage is Other"
            );
        }
        assert!(markdown(&t).contains("| Set RHS (%) |"));
    }

    /// A span given a device time records it, and keeps its host time beside it.
    #[test]
    fn device_times_replace_host_times() {
        let sub = tracing_subscriber::registry().with(TimingLayer);
        let d = tracing::Dispatch::new(sub);
        std::thread::Builder::new()
            .name("ST9".into())
            .spawn(move || {
                tracing::dispatcher::with_default(&d, || {
                    let _l = tracing::info_span!("Main Loop").entered();
                    let _s = tracing::info_span!("Project Velocity").entered();
                    std::thread::sleep(std::time::Duration::from_millis(30));
                    span_device_seconds(0.01);
                })
            })
            .unwrap()
            .join()
            .unwrap();
        let snap = snapshot();
        let a = &snap["ST9"];
        assert_eq!(a["Project Velocity"], 0.01);
        assert!(a["Project Velocity (host)"] >= 0.03);
        let mut only = BTreeMap::new();
        only.insert("ST9".to_string(), a.clone());
        let t = table(&[only], None);
        let c = &t.columns[0];
        assert!(c.host_seconds["Project Velocity"] >= 0.03);
        assert!(
            c.percent["Other"] > 50.0,
            "the host-only part is Other: {c:?}"
        );
        assert!(markdown(&t).contains("| Project Velocity | 0.03"));
    }
}
