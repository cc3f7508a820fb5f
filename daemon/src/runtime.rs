//! The flight thread: the HAL, the flight core and the commander, once per tick, on a thread of
//! its own. Requests arrive through a bounded queue drained at the start of each tick (a full
//! queue refuses, it never blocks the async side or the tick); the latest state leaves through a
//! `watch` channel (the flight thread only ever replaces the value — it never waits on a reader).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use t3_hal::Hal;

use crate::commander::{Outcome, Request};
// The flight loop and the state it publishes live in modules of their own (sans-IO); they are
// re-exported here, where the daemon's users have always found them.
pub use crate::flight_loop::{FlightLoop, apply_param};
pub use crate::status::{Note, SensorHealth, Snapshot, device_notes, initial_snapshot};

/// A request with the channel its answer goes back on.
#[derive(Debug)]
pub struct Envelope {
    /// The request.
    pub request: Request,
    /// Where the outcome goes (a send never blocks).
    pub reply: tokio::sync::oneshot::Sender<Outcome>,
}

/// A handle to send requests into the flight thread.
#[derive(Debug, Clone)]
pub struct Requests(SyncSender<Envelope>);

impl Requests {
    /// Queues a request; `None` when the queue is full (answer TEMPORARILY_REJECTED).
    pub fn send(&self, request: Request) -> Option<tokio::sync::oneshot::Receiver<Outcome>> {
        let (reply, rx) = tokio::sync::oneshot::channel();
        match self.0.try_send(Envelope { request, reply }) {
            Ok(()) => Some(rx),
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => None,
        }
    }
}

/// The flight thread's ends of the channels.
pub struct FlightChannels {
    pub(crate) requests: Receiver<Envelope>,
    snapshot: SyncSender<Snapshot>,
    pulse: Arc<Pulse>,
    /// Requests for the first tick, in order ([`FlightChannels::at_start`]).
    startup: Vec<Request>,
}

/// The flight thread's pulse, for the daemon's watchdog: a count of the ticks it published, and
/// why it ended once it has (set by [`Pulse::end`], or by the [`PulseGuard`] the thread holds
/// when it unwinds).
#[derive(Debug, Default)]
pub struct Pulse {
    ticks: std::sync::atomic::AtomicU64,
    ended: std::sync::Mutex<Option<String>>,
    stopped: AtomicBool,
}

impl Pulse {
    /// Ticks published so far.
    pub fn ticks(&self) -> u64 {
        self.ticks.load(Ordering::Relaxed)
    }

    /// Why the flight thread ended, once it has.
    pub fn ended(&self) -> Option<String> {
        self.ended.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// The flight thread stopped because it was asked to (not a failure).
    pub fn stopped(&self) -> bool {
        self.stopped.load(Ordering::Relaxed)
    }

    /// Records a stop that was asked for.
    pub fn stop_cleanly(&self) {
        self.stopped.store(true, Ordering::Relaxed);
    }

    /// Records why the flight thread ends (the first reason given stands).
    pub fn end(&self, why: &str) {
        let mut e = self.ended.lock().unwrap_or_else(|e| e.into_inner());
        if e.is_none() {
            *e = Some(why.to_owned());
        }
    }
}

/// Held by the flight thread: when it is dropped without a reason given (a panic unwinding),
/// the pulse records that the thread died.
pub struct PulseGuard(pub Arc<Pulse>);

impl Drop for PulseGuard {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.end("the flight thread panicked");
        } else if !self.0.stopped() {
            self.0.end("the flight thread ended");
        }
    }
}

impl FlightChannels {
    /// A request the flight thread applies at its first tick, before any from the queue: the
    /// stored parameters and plans. Not through the bounded queue, where the 65th would drop
    /// silently before the flight thread exists to drain it.
    pub fn at_start(&mut self, request: Request) {
        self.startup.push(request);
    }

    /// Publishes the snapshot of a tick without ever waiting: a relay thread puts it into the
    /// watch. Writing the watch takes its lock, which a telemetry task may hold for as long as
    /// that task is descheduled — and the flight thread, at real-time priority on the vehicle,
    /// must not wait on a normal-priority thread (the soak test saw 80 ms stalls). A full queue
    /// drops the snapshot: the next tick's follows 2 ms later.
    pub fn publish(&self, snapshot: Snapshot) {
        self.pulse.ticks.fetch_add(1, Ordering::Relaxed);
        let _ = self.snapshot.try_send(snapshot);
    }

    /// The pulse the watchdog reads.
    pub fn pulse(&self) -> Arc<Pulse> {
        self.pulse.clone()
    }
}

/// Creates the channels: the request handle, the snapshot receiver, and the flight side (and
/// the relay thread between the flight side and the snapshot's watch, which ends with it).
pub fn channels(
    initial: Snapshot,
) -> (
    Requests,
    tokio::sync::watch::Receiver<Snapshot>,
    FlightChannels,
) {
    // Bounded: 64 requests are far more than any ground station sends within one tick.
    let (tx, rx) = std::sync::mpsc::sync_channel(64);
    let (stx, srx) = tokio::sync::watch::channel(initial);
    let (ptx, prx) = std::sync::mpsc::sync_channel::<Snapshot>(4);
    std::thread::Builder::new()
        .name("snapshot".into())
        .spawn(move || {
            while let Ok(mut s) = prx.recv() {
                while let Ok(newer) = prx.try_recv() {
                    s = newer;
                }
                stx.send_replace(s);
            }
        })
        .map_err(|e| tracing::error!("snapshot relay thread: {e}"))
        .ok();
    (
        Requests(tx),
        srx,
        FlightChannels {
            requests: rx,
            snapshot: ptx,
            pulse: Arc::default(),
            startup: Vec::new(),
        },
    )
}

/// The flight thread's edges of a tick: the requests of the start-up and of the links' queue
/// (each answered; a parameter also goes to the flight log), the command to the HAL, the
/// snapshot to the links and the sample to the flight log.
struct ThreadEdges<'a, H> {
    hal: &'a mut H,
    ch: &'a mut FlightChannels,
    log: Option<&'a crate::flight_log::LogSender>,
    /// The HAL's and the logger's last word for the operator.
    note: &'a mut Note,
    /// Whether the flight log was written at the last tick (`None`: no log).
    last_logging: &'a mut Option<bool>,
    devices_ready: bool,
}

impl<H: Hal> crate::flight_loop::TickEdges for ThreadEdges<'_, H> {
    type Error = t3_hal::HalError;

    fn requests(&mut self, fl: &mut FlightLoop) {
        let log = self.log;
        let log_param = |request: &Request| {
            if let (Some(l), Request::Param { index, value }) = (log, request) {
                l.send(crate::flight_log::LogRecord::Param(*index, *value));
            }
        };
        for request in std::mem::take(&mut self.ch.startup) {
            log_param(&request);
            fl.request(request);
        }
        while let Ok(env) = self.ch.requests.try_recv() {
            log_param(&env.request);
            let outcome = match env.request {
                // The HAL breaks it (the simulator) or refuses (real devices); the operator is
                // told what broke.
                Request::InjectFailure(f) => match self.hal.inject_failure(f) {
                    Ok(text) => {
                        tracing::warn!(?f, "{text}");
                        fl.announce(text);
                        crate::commander::Outcome::Accepted
                    }
                    Err(t3_hal::failure::FailureRefused::Unsupported) => {
                        crate::commander::Outcome::Unsupported(format!(
                            "Failure injection: the simulator cannot make the {:?} {:?}",
                            f.unit, f.kind
                        ))
                    }
                    Err(e) => crate::commander::Outcome::Denied(format!("Failure injection: {e}")),
                },
                r => fl.request(r),
            };
            // The requester may have given up waiting: nothing to do then.
            let _ = env.reply.send(outcome);
        }
    }

    fn write(&mut self, cmd: &t3_hal::types::ActuatorCommand) -> Result<(), t3_hal::HalError> {
        self.hal.write_actuators(cmd)
    }

    fn publish(
        &mut self,
        fl: &FlightLoop,
        tick: &t3_hal::types::Tick,
        cmd: t3_hal::types::ActuatorCommand,
    ) {
        let logging = self.log.map(crate::flight_log::LogSender::healthy);
        if logging != *self.last_logging {
            match logging {
                Some(false) => {
                    *self.note = self
                        .note
                        .next("Flight log cannot be written (disk full or read-only?)")
                }
                Some(true) if *self.last_logging == Some(false) => {
                    *self.note = self.note.next("Flight log written again")
                }
                _ => {}
            }
            *self.last_logging = logging;
        }
        let mut snap = fl.snapshot(cmd, self.hal.late_ticks());
        snap.tick_work = self.hal.tick_work();
        snap.hal_note = *self.note;
        snap.devices_ready = self.devices_ready;
        snap.logging = logging;
        self.ch.publish(snap);
        if let Some(l) = self.log {
            let sample = crate::flight_log::log_sample(fl, tick, snap, self.hal.truth());
            l.send(crate::flight_log::LogRecord::Sample(sample));
        }
    }
}

/// Runs the flight loop on `hal` until `stop` is set or the HAL fails. `utc_at_zero` sets the
/// vehicle's clock (UTC, Unix seconds, at flight time zero); `rc_sticks` flies from an RC
/// receiver's sticks.
pub fn run_flight<H: Hal>(
    vehicle: &t3_config::Vehicle,
    mut hal: H,
    mut ch: FlightChannels,
    stop: Arc<AtomicBool>,
    utc_at_zero: Option<f64>,
    rc_sticks: Option<crate::commander::RcSticks>,
    log: Option<crate::flight_log::LogSender>,
) -> Result<(), t3_hal::HalError> {
    let mut fl = FlightLoop::new(vehicle);
    fl.set_rc_sticks(rc_sticks);
    if let Some(utc) = utc_at_zero {
        fl.set_utc_at_zero(utc);
    }
    let mut devices = hal.devices();
    let mut note = Note::default();
    let mut ticks = 0u64;
    let mut last_cmd = t3_hal::types::ActuatorCommand::Disarmed;
    let mut last_logging = log.as_ref().map(|_| true);
    while !stop.load(Ordering::Relaxed) {
        let tick = match hal.wait_tick() {
            Ok(t) => t,
            // The primary IMU fell silent (a device lost): the flight thread lives on, holding
            // the last command, and says so; the estimator sees no samples and is unhealthy.
            Err(t3_hal::HalError::ImuTimeout { timeout_ms }) => {
                if note.text() != "primary IMU silent" {
                    tracing::warn!("no primary IMU sample within {timeout_ms} ms");
                    note = note.next("primary IMU silent");
                }
                hal.write_actuators(&last_cmd)?;
                let mut snap = fl.snapshot(last_cmd, hal.late_ticks());
                snap.hal_note = note;
                snap.devices_ready = false;
                ch.publish(snap);
                continue;
            }
            Err(e) => return Err(e),
        };
        ticks += 1;
        if ticks.is_multiple_of(250) {
            let now = hal.devices();
            for text in device_notes(&devices, &now) {
                tracing::warn!("{text}");
                note = note.next(&text);
            }
            devices = now;
        }
        let devices_ready = devices.iter().all(|d| d.ready);
        last_cmd = fl.step(
            &tick,
            &mut ThreadEdges {
                hal: &mut hal,
                ch: &mut ch,
                log: log.as_ref(),
                note: &mut note,
                last_logging: &mut last_logging,
                devices_ready,
            },
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;
    use crate::core::FuselageMode;

    /// Start-up requests are all applied, however many: before, the stored parameters went
    /// through the 64-slot request queue before the flight thread existed, and the 65th
    /// dropped silently.
    #[test]
    fn every_start_up_request_is_applied_past_the_queue_size() {
        let vehicle = t3_config::Vehicle::default();
        let (_requests, snapshot, mut ch) = channels(initial_snapshot());
        let gain = crate::params::index_of("MPC_XY_P").unwrap();
        for k in 0..100 {
            ch.at_start(Request::Param {
                index: gain,
                value: 0.9 + f64::from(k) * 0.001,
            });
        }
        ch.at_start(Request::Param {
            index: crate::params::index_of("T3_FUSE_MODE").unwrap(),
            value: 1.0,
        });
        let hal = t3_hal::sim::SimHal::new(&vehicle, t3_hal::sim::SimHalConfig::default()).unwrap();
        let stop = Arc::new(AtomicBool::new(false));
        let stop_flight = stop.clone();
        let flight = std::thread::spawn(move || {
            run_flight(&vehicle, hal, ch, stop_flight, None, None, None)
        });
        // Lockstep: the flight thread runs as fast as it can; a few ticks are enough. The bound
        // only ends a broken run (a loaded machine takes milliseconds).
        let mut seen = None;
        for _ in 0..60_000 {
            let s = *snapshot.borrow();
            if s.t > 0.1 {
                seen = Some(s.fuselage);
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        stop.store(true, Ordering::Relaxed);
        flight.join().unwrap().unwrap();
        assert_eq!(
            seen,
            Some(FuselageMode::Follow),
            "the 101st start-up request"
        );
    }
}
