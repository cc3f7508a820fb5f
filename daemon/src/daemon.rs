//! Starting the daemon: the flight thread on the simulator HAL (paced to the wall clock at a
//! speed factor) and the MAVLink links on the tokio runtime.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use t3_hal::sim::{Pacing, SimHal, SimHalConfig};
use tokio_util::sync::CancellationToken;

use crate::link::{LinkKind, LinkVehicle, UdpLinkConfig, serve};
use crate::runtime::{channels, initial_snapshot, run_flight};
use crate::scenario::{GnssGrade, scenario_vehicle};

/// What `t3d` runs.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// Simulated time per wall-clock second.
    pub speed: f64,
    /// Noise seed.
    pub seed: u64,
    /// UDP links.
    pub links: Vec<UdpLinkConfig>,
    /// TCP servers (each accepted connection is a peer).
    pub tcp_servers: Vec<SocketAddr>,
}

impl Default for DaemonConfig {
    /// As PX4 SITL: a ground-station link sending to 14550 and an API link sending to 14540.
    fn default() -> Self {
        let any = |port: u16| SocketAddr::from(([0, 0, 0, 0], port));
        let local = |port: u16| SocketAddr::from(([127, 0, 0, 1], port));
        Self {
            speed: 1.0,
            seed: 1,
            links: vec![
                UdpLinkConfig {
                    bind: any(18570),
                    peer: Some(local(14550)),
                    kind: LinkKind::Gcs,
                },
                UdpLinkConfig {
                    bind: any(14580),
                    peer: Some(local(14540)),
                    kind: LinkKind::Onboard,
                },
            ],
            tcp_servers: vec![any(5760)],
        }
    }
}

/// A running daemon.
pub struct Running {
    /// The bound addresses of the links, in configuration order: UDP links, then TCP servers.
    pub links: Vec<SocketAddr>,
    flight: std::thread::JoinHandle<Result<(), t3_hal::HalError>>,
    stop: Arc<AtomicBool>,
    snapshot: tokio::sync::watch::Receiver<crate::runtime::Snapshot>,
}

impl Running {
    /// The vehicle's latest state.
    pub fn snapshot(&self) -> crate::runtime::Snapshot {
        *self.snapshot.borrow()
    }

    /// Stops the flight thread and waits for it.
    pub fn stop(self) -> Result<(), t3_hal::HalError> {
        self.stop.store(true, Ordering::Relaxed);
        self.flight.join().unwrap_or_else(|_| {
            Err(t3_hal::HalError::Config(
                "the flight thread panicked".into(),
            ))
        })
    }
}

/// Starts the flight thread and the links; `cancel` stops the links.
pub async fn start(cfg: DaemonConfig, cancel: CancellationToken) -> anyhow::Result<Running> {
    if !(cfg.speed.is_finite() && cfg.speed > 0.0) {
        anyhow::bail!("--speed must be a positive number, got {}", cfg.speed);
    }
    let vehicle = scenario_vehicle(&t3_config::Vehicle::default(), GnssGrade::Rtk);
    let hal = SimHal::new(
        &vehicle,
        SimHalConfig {
            pacing: Pacing::RealTime { speed: cfg.speed },
            world: t3_sim::world::WorldParams {
                seed: cfg.seed,
                ..Default::default()
            },
            ..SimHalConfig::default()
        },
    )?;
    let (requests, snapshot, flight_side) = channels(initial_snapshot());
    let link_vehicle = LinkVehicle {
        joint_travel: [
            vehicle.joint.roll_travel_deg.to_radians(),
            vehicle.joint.pitch_travel_deg.to_radians(),
        ],
    };
    let stop = Arc::new(AtomicBool::new(false));
    let stop_flight = stop.clone();
    let flight = std::thread::Builder::new()
        .name("flight".into())
        .spawn(move || run_flight(&vehicle, hal, flight_side, stop_flight))?;
    let links = serve(
        cfg.links,
        cfg.tcp_servers,
        link_vehicle,
        requests,
        snapshot.clone(),
        cancel.clone(),
    )
    .await?;
    let stop_on_cancel = stop.clone();
    tokio::spawn(async move {
        cancel.cancelled().await;
        stop_on_cancel.store(true, Ordering::Relaxed);
    });
    Ok(Running {
        links,
        flight,
        stop,
        snapshot,
    })
}
