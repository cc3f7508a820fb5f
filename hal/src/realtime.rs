//! Real-time scheduling of the threads that fly: the flight thread, and the readers of the IMUs
//! that pace it (a loaded companion computer must not delay an IMU sample on its way to the
//! flight core any more than the tick itself).

/// The priority of the flight thread and of the IMU readers (SCHED_FIFO, of 1–99): above any
/// normal-priority process, below the kernel's own real-time threads.
pub const FLIGHT_PRIORITY: u8 = 60;

/// Puts the calling thread at SCHED_FIFO `priority` (1–99), if the process may (root,
/// CAP_SYS_NICE, or an RLIMIT_RTPRIO that allows it); the reason when it may not.
pub fn fifo(priority: u8) -> Result<(), String> {
    #[cfg(unix)]
    {
        use thread_priority::unix::{
            RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
            thread_native_id,
        };
        use thread_priority::{ThreadPriority, ThreadPriorityValue};
        let value = ThreadPriorityValue::try_from(priority).map_err(|e| e.to_string())?;
        set_thread_priority_and_policy(
            thread_native_id(),
            ThreadPriority::Crossplatform(value),
            ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
        )
        .map_err(|e| format!("{e:?}"))
    }
    #[cfg(not(unix))]
    {
        let _ = priority;
        Err("not on this platform".into())
    }
}
