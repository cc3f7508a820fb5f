//! The links' background watches: the ground-station heartbeat monitor (GCS lost and regained,
//! as edges the flight loop must take), the flight thread's watchdog, failed saves told to the
//! operator, and the signing timestamp saved.

use super::*;

/// A ground station unheard for this long is lost (PX4's COM_DL_LOSS_T default).
pub const GCS_LOSS: Duration = Duration::from_secs(10);
/// The ground-station link's state as the flight loop was told it: the edges of "heard within
/// [`GCS_LOSS`]", each delivered until the flight loop has taken it.
#[derive(Debug, Default)]
pub(in crate::link) struct GcsEdges {
    /// What the flight loop knows (`None`: nothing yet).
    pub(in crate::link) told: Option<bool>,
}
impl GcsEdges {
    /// One look: `heard`, how long ago a ground station was last heard (`None`: never);
    /// `deliver` hands the state to the flight loop and says whether it took it (a full request
    /// queue does not: the edge is then tried again at the next look, never lost). Returns the
    /// news for the operator: `Some(connected)` when an edge other than the first heartbeat was
    /// delivered.
    pub(in crate::link) fn look(
        &mut self,
        heard: Option<Duration>,
        deliver: impl FnOnce(bool) -> bool,
    ) -> Option<bool> {
        let now_connected = heard? < GCS_LOSS;
        if self.told == Some(now_connected) || !deliver(now_connected) {
            return None;
        }
        // The first heartbeat is not news.
        let news = self.told.is_some() || !now_connected;
        self.told = Some(now_connected);
        news.then_some(now_connected)
    }
}
/// Watches the ground stations' heartbeats: tells every link and the flight thread when the last
/// one falls silent for [`GCS_LOSS`], and when one is heard again.
pub(in crate::link) async fn gcs_monitor(shared: Arc<Shared>, cancel: CancellationToken) {
    let mut every = tokio::time::interval(Duration::from_millis(250));
    let mut edges = GcsEdges::default();
    loop {
        tokio::select! {
            _ = cancel.cancelled() => return,
            _ = every.tick() => {}
        }
        let heard = *shared.gcs_heard.lock().unwrap_or_else(|e| e.into_inner());
        let news = edges.look(heard.map(|at| at.elapsed()), |connected| {
            shared
                .requests
                .send(Request::GroundStation { connected })
                .is_some()
        });
        if let Some(now_connected) = news {
            let (severity, text) = if now_connected {
                (
                    mav::MavSeverity::MAV_SEVERITY_INFO,
                    "Ground station link regained",
                )
            } else {
                (
                    mav::MavSeverity::MAV_SEVERITY_CRITICAL,
                    "Ground station link lost",
                )
            };
            tracing::warn!("{text}");
            shared.tell_all(severity, text).await;
        }
    }
}
/// Tells every ground station when a file of the state directory could not be written (a full
/// or read-only disk): a parameter or a mission that the vehicle will not have after a restart
/// is something the operator must know, not a line on the companion computer's console.
pub(in crate::link) async fn report_failed_saves(
    saver: crate::persist::Saver,
    what: &'static str,
    shared: Arc<Shared>,
    cancel: CancellationToken,
) {
    let mut results = saver.results();
    loop {
        tokio::select! {
            _ = cancel.cancelled() => return,
            r = results.changed() => if r.is_err() { return },
        }
        let ok = results.borrow_and_update().1;
        if !ok {
            let text = format!("{what} not saved: the state directory cannot be written");
            tracing::error!("{text}");
            shared
                .tell_all(mav::MavSeverity::MAV_SEVERITY_ERROR, &text)
                .await;
        }
    }
}
/// What the links' watchdog of the flight thread needs.
#[derive(Debug, Clone)]
pub struct Watchdog {
    /// The flight thread's pulse.
    pub pulse: Arc<crate::runtime::Pulse>,
    /// No tick for this long (wall clock) is a stall.
    pub stall: Duration,
    /// Where the finding goes (the daemon's owner exits on it).
    pub failed: tokio::sync::watch::Sender<Option<String>>,
}
/// Watches the flight thread: once it has ended (an error, a panic) or published no tick for
/// [`Watchdog::stall`], every ground station is told at once (STATUSTEXT CRITICAL, and a
/// HEARTBEAT that no longer claims a healthy vehicle: MAV_STATE_EMERGENCY if it was armed,
/// MAV_STATE_CRITICAL if not; SYS_STATUS without the health of what the thread provided), it is
/// logged, and the finding is handed on (t3d exits with status 1 for its service manager to
/// restart it; on the vehicle the servos' and ESCs' own timeouts take over).
pub(in crate::link) async fn flight_watchdog(
    w: Watchdog,
    shared: Arc<Shared>,
    cancel: CancellationToken,
) {
    let mut every = tokio::time::interval(Duration::from_millis(50));
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut last = (w.pulse.ticks(), tokio::time::Instant::now());
    let mut stalled = false;
    loop {
        tokio::select! {
            biased;
            _ = cancel.cancelled() => return,
            _ = every.tick() => {}
        }
        if w.pulse.stopped() || cancel.is_cancelled() {
            return;
        }
        let n = w.pulse.ticks();
        if n != last.0 {
            last = (n, tokio::time::Instant::now());
            if stalled {
                // Ticking again (a stall, not an end): said, and the health comes back. The
                // finding stands (t3d is on its way to a restart by then).
                stalled = false;
                let text = "Flight thread ticking again";
                tracing::warn!("{text}");
                *shared
                    .flight_failure
                    .lock()
                    .unwrap_or_else(|e| e.into_inner()) = None;
                shared
                    .tell_all(mav::MavSeverity::MAV_SEVERITY_WARNING, text)
                    .await;
            }
        }
        let silent = last.1.elapsed();
        let (text, end) = match w.pulse.ended() {
            Some(why) => (format!("Flight thread ended: {why}"), true),
            None if n > 0 && silent > w.stall && !stalled => (
                format!(
                    "Flight thread stalled: no tick for {:.1} s",
                    silent.as_secs_f64()
                ),
                false,
            ),
            None => continue,
        };
        tracing::error!("{text}");
        *shared
            .flight_failure
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = Some(text.clone());
        shared
            .tell_all(mav::MavSeverity::MAV_SEVERITY_CRITICAL, &text)
            .await;
        if let Some(links) = shared.links.get() {
            let hb = heartbeat(&shared, &shared.snap());
            for l in links {
                l.broadcast(&hb).await;
            }
        }
        w.failed.send_replace(Some(text));
        if end {
            return;
        }
        stalled = true;
    }
}
/// Saves the signing timestamp once a minute (every 30 s) and at shutdown.
pub(in crate::link) async fn save_signing_timestamp(
    signer: Arc<signing::Signer>,
    path: std::path::PathBuf,
    cancel: CancellationToken,
) {
    let mut every = tokio::time::interval(Duration::from_secs(30));
    loop {
        let stop = tokio::select! {
            _ = cancel.cancelled() => true,
            _ = every.tick() => false,
        };
        let text = format!("{}\n", signer.timestamp());
        let p = path.clone();
        let r =
            tokio::task::spawn_blocking(move || crate::persist::write_atomic(&p, text.as_bytes()))
                .await;
        if let Ok(Err(e)) = r {
            tracing::error!("signing timestamp {}: {e}", path.display());
        }
        if stop {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A ground-station edge the flight loop could not take (its request queue full) is
    /// delivered at the next look, not lost: before, the link was marked lost before the send,
    /// and a refused send lost the edge for good.
    #[test]
    fn a_ground_station_edge_refused_by_a_full_queue_is_delivered_at_the_next_look() {
        let mut e = GcsEdges::default();
        let fresh = Some(Duration::from_millis(100));
        let silent = Some(GCS_LOSS + Duration::from_millis(1));
        assert_eq!(e.look(None, |_| panic!("nothing heard yet")), None);
        // The first heartbeat: delivered, not news.
        assert_eq!(e.look(fresh, |c| c), None);
        assert_eq!(e.told, Some(true));
        assert_eq!(e.look(fresh, |_| panic!("no edge")), None);
        // Lost while the queue is full: refused twice, then taken — and announced once.
        let mut tries = Vec::new();
        assert_eq!(
            e.look(silent, |c| {
                tries.push(c);
                false
            }),
            None
        );
        assert_eq!(
            e.look(silent, |c| {
                tries.push(c);
                false
            }),
            None
        );
        assert_eq!(
            e.look(silent, |c| {
                tries.push(c);
                true
            }),
            Some(false)
        );
        assert_eq!(tries, [false, false, false]);
        assert_eq!(e.look(silent, |_| panic!("delivered already")), None);
        // Regained.
        assert_eq!(e.look(fresh, |c| c), Some(true));
    }
}
