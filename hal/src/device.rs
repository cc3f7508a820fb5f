//! Narrow device traits, null devices for absent hardware, and [`DeviceHal`]: the aggregate that
//! paces ticks on the primary IMU. The serial backend implements these traits per driver; the
//! flight core sees only [`Hal`].

use crate::types::{
    ActuatorCommand, BaroSample, BatterySample, GnssSample, ImuSample, MagSample, RcInput,
    ServoFeedback, ServoOutput, Tick, Timestamp,
};
use crate::{Hal, HalError};

/// An inertial measurement unit.
pub trait Imu {
    /// Blocks until the next sample or the timeout (µs); `Ok(None)` on timeout.
    fn wait_sample(&mut self, timeout_us: u64) -> Result<Option<ImuSample>, HalError>;
    /// The next queued sample, if any, without blocking.
    fn poll(&mut self) -> Option<ImuSample>;
}

/// A GNSS receiver.
pub trait Gnss {
    /// The newest solution, if one arrived.
    fn poll(&mut self) -> Option<GnssSample>;
}

/// A barometer.
pub trait Barometer {
    /// The newest reading, if one arrived.
    fn poll(&mut self) -> Option<BaroSample>;
}

/// A magnetometer.
pub trait Magnetometer {
    /// The newest reading, if one arrived.
    fn poll(&mut self) -> Option<MagSample>;
}

/// The servo bus (both linkage servos).
pub trait ServoBus {
    /// Sends the command.
    fn write(&mut self, output: &ServoOutput) -> Result<(), HalError>;
    /// The newest present-position reading, if one arrived.
    fn poll_feedback(&mut self) -> Option<ServoFeedback>;
}

/// The motor outputs (ESCs).
pub trait MotorOutput {
    /// Normalised thrusts 0–1, or `None`: disarmed (motors stopped).
    fn write(&mut self, motors: Option<&[f64; 4]>) -> Result<(), HalError>;
}

/// The battery monitor.
pub trait BatteryMonitor {
    /// The newest reading, if one arrived.
    fn poll(&mut self) -> Option<BatterySample>;
}

/// The RC receiver.
pub trait RcReceiver {
    /// The newest frame, if one arrived.
    fn poll(&mut self) -> Option<RcInput>;
}

/// A device that is absent: it never delivers a sample and accepts every command.
#[derive(Debug, Clone, Copy, Default)]
pub struct NullDevice;

impl Imu for NullDevice {
    fn wait_sample(&mut self, _timeout_us: u64) -> Result<Option<ImuSample>, HalError> {
        Ok(None)
    }
    fn poll(&mut self) -> Option<ImuSample> {
        None
    }
}
impl Gnss for NullDevice {
    fn poll(&mut self) -> Option<GnssSample> {
        None
    }
}
impl Barometer for NullDevice {
    fn poll(&mut self) -> Option<BaroSample> {
        None
    }
}
impl Magnetometer for NullDevice {
    fn poll(&mut self) -> Option<MagSample> {
        None
    }
}
impl ServoBus for NullDevice {
    fn write(&mut self, _output: &ServoOutput) -> Result<(), HalError> {
        Ok(())
    }
    fn poll_feedback(&mut self) -> Option<ServoFeedback> {
        None
    }
}
impl MotorOutput for NullDevice {
    fn write(&mut self, _motors: Option<&[f64; 4]>) -> Result<(), HalError> {
        Ok(())
    }
}
impl BatteryMonitor for NullDevice {
    fn poll(&mut self) -> Option<BatterySample> {
        None
    }
}
impl RcReceiver for NullDevice {
    fn poll(&mut self) -> Option<RcInput> {
        None
    }
}

/// The devices of a vehicle; any of them may be a [`NullDevice`].
pub struct Devices {
    /// TGP IMU: the primary, which paces the ticks.
    pub imu_tgp: Box<dyn Imu + Send>,
    /// FP IMU.
    pub imu_fp: Box<dyn Imu + Send>,
    /// GNSS.
    pub gnss: Box<dyn Gnss + Send>,
    /// Barometer.
    pub baro: Box<dyn Barometer + Send>,
    /// Magnetometer.
    pub mag: Box<dyn Magnetometer + Send>,
    /// Servo bus.
    pub servos: Box<dyn ServoBus + Send>,
    /// Motors.
    pub motors: Box<dyn MotorOutput + Send>,
    /// Battery monitor.
    pub battery: Box<dyn BatteryMonitor + Send>,
    /// RC receiver.
    pub rc: Box<dyn RcReceiver + Send>,
}

impl Default for Devices {
    /// Every device absent.
    fn default() -> Self {
        Self {
            imu_tgp: Box::new(NullDevice),
            imu_fp: Box::new(NullDevice),
            gnss: Box::new(NullDevice),
            baro: Box::new(NullDevice),
            mag: Box::new(NullDevice),
            servos: Box::new(NullDevice),
            motors: Box::new(NullDevice),
            battery: Box::new(NullDevice),
            rc: Box::new(NullDevice),
        }
    }
}

/// Mean of IMU samples, accumulated within one tick.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ImuAccumulator {
    sum: Option<ImuSample>,
}

impl ImuAccumulator {
    pub(crate) fn add(&mut self, s: &ImuSample) {
        self.sum = Some(match self.sum {
            None => *s,
            Some(a) => ImuSample {
                t: s.t,
                gyro_frd: a.gyro_frd + s.gyro_frd,
                accel_frd: a.accel_frd + s.accel_frd,
                count: a.count + s.count,
            },
        });
    }
    pub(crate) fn take(&mut self) -> Option<ImuSample> {
        self.sum.take().map(|a| {
            let n = f64::from(a.count.max(1));
            ImuSample {
                t: a.t,
                gyro_frd: a.gyro_frd / n,
                accel_frd: a.accel_frd / n,
                count: a.count,
            }
        })
    }
}

/// A HAL over real devices: each tick waits for `imu_samples_per_tick` samples of the primary
/// (TGP) IMU, then drains every other device.
pub struct DeviceHal {
    devices: Devices,
    imu_samples_per_tick: u32,
    imu_timeout_us: u64,
    now: Timestamp,
}

impl DeviceHal {
    /// A HAL over `devices`, one tick per `imu_samples_per_tick` primary IMU samples.
    pub fn new(
        devices: Devices,
        imu_samples_per_tick: u32,
        imu_timeout_us: u64,
    ) -> Result<Self, HalError> {
        if imu_samples_per_tick == 0 {
            return Err(HalError::Config(
                "imu_samples_per_tick must be at least 1".into(),
            ));
        }
        Ok(Self {
            devices,
            imu_samples_per_tick,
            imu_timeout_us,
            now: Timestamp::default(),
        })
    }
}

impl DeviceHal {
    /// Drives the outputs directly, outside the flight core (bench tests: one motor, one servo):
    /// `motors` `None` stops them.
    pub fn write_outputs(
        &mut self,
        motors: Option<&[f64; 4]>,
        servos: &ServoOutput,
    ) -> Result<(), HalError> {
        self.devices.motors.write(motors)?;
        self.devices.servos.write(servos)
    }

    /// The newest servo feedback, if one arrived.
    pub fn poll_servo_feedback(&mut self) -> Option<ServoFeedback> {
        self.devices.servos.poll_feedback()
    }
}

impl Hal for DeviceHal {
    fn wait_tick(&mut self) -> Result<Tick, HalError> {
        let mut tgp = ImuAccumulator::default();
        let mut got = 0;
        while got < self.imu_samples_per_tick {
            match self.devices.imu_tgp.wait_sample(self.imu_timeout_us)? {
                Some(s) => {
                    tgp.add(&s);
                    got += 1;
                }
                None => {
                    return Err(HalError::ImuTimeout {
                        timeout_ms: self.imu_timeout_us / 1000,
                    });
                }
            }
        }
        let mut fp = ImuAccumulator::default();
        while let Some(s) = self.devices.imu_fp.poll() {
            fp.add(&s);
        }
        let imu_tgp = tgp.take();
        if let Some(s) = &imu_tgp {
            self.now = s.t;
        }
        Ok(Tick {
            now: self.now,
            imu_tgp,
            imu_fp: fp.take(),
            gnss: self.devices.gnss.poll(),
            baro: self.devices.baro.poll(),
            mag: self.devices.mag.poll(),
            servo: self.devices.servos.poll_feedback(),
            battery: self.devices.battery.poll(),
            rc: self.devices.rc.poll(),
        })
    }

    fn write_actuators(&mut self, command: &ActuatorCommand) -> Result<(), HalError> {
        match command {
            ActuatorCommand::Disarmed => {
                self.devices.motors.write(None)?;
                self.devices.servos.write(&ServoOutput::Angle([0.0, 0.0]))
            }
            ActuatorCommand::Armed { servos, .. } => {
                self.devices.motors.write(Some(&command.motors()))?;
                self.devices.servos.write(servos)
            }
        }
    }

    fn now(&self) -> Timestamp {
        self.now
    }
}
