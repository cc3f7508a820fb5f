//! The lockstep runners' edges of a tick ([`t3_vehicle::flight_loop::TickEdges`]): a simulator
//! the command is written to, a script that is the tick's requests (and whatever it does to the
//! simulated world), and the flight log, written without dropping a sample (the simulator waits
//! for the logger; nothing waits on a clock).

use t3_hal::sim::SimHal;
use t3_hal::types::{ActuatorCommand, Tick};
use t3_hal::{Hal, HalError};
use t3_log::flight_log::{LogRecord, LogSender, log_sample};
use t3_vehicle::flight_loop::{FlightLoop, TickEdges};

/// A simulator, a script and, when asked for, the flight log.
pub struct Lockstep<'a, F> {
    /// The simulator.
    pub hal: &'a mut SimHal,
    /// The tick's requests, given the flight loop and the simulator.
    pub script: F,
    /// Where each tick's sample goes.
    pub log: Option<&'a LogSender>,
}

impl<F: FnMut(&mut FlightLoop, &mut SimHal)> TickEdges for Lockstep<'_, F> {
    type Error = HalError;

    fn requests(&mut self, fl: &mut FlightLoop) {
        (self.script)(fl, self.hal);
    }

    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), HalError> {
        self.hal.write_actuators(cmd)
    }

    fn publish(&mut self, fl: &FlightLoop, tick: &Tick, cmd: ActuatorCommand) {
        if let Some(l) = self.log {
            let sample = log_sample(fl, tick, fl.snapshot(cmd, 0), self.hal.truth());
            l.send_blocking(LogRecord::Sample(sample));
        }
    }
}
