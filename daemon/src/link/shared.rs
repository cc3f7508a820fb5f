//! The state every link shares ([`Shared`]: the flight thread's requests and snapshot, the
//! parameter and mission stores, routes, savers, the signer): how it is made from the
//! [`LinkSetup`], and what all links do with it (tell every ground station, save).

use super::*;

/// The state the links share, from the setup (the parameter and mission savers start here).
pub(in crate::link) fn shared_state(
    setup: &LinkSetup,
    requests: Requests,
    snapshot: tokio::sync::watch::Receiver<Snapshot>,
    cancel: &CancellationToken,
) -> Arc<Shared> {
    let mut store = ParamStore::default();
    for (index, value) in &setup.params {
        store.set_index(*index, *value);
    }
    let param_saver = setup.state_dir.as_ref().map(|dir| {
        crate::persist::spawn_saver(dir.join(crate::persist::PARAMS_FILE), cancel.clone())
    });
    let mission_saver = setup.state_dir.as_ref().map(|dir| {
        crate::persist::spawn_saver(dir.join(crate::persist::MISSION_FILE), cancel.clone())
    });
    let mut missions = t3_mission::MissionServer::default();
    for (list, items) in &setup.lists {
        if let Err(e) = missions.set_list(*list, items.clone()) {
            tracing::error!("stored {list:?} list refused: {e}");
        }
    }
    let _ = missions.take_changed(); // the flight thread has them already
    let metadata = metadata::Metadata::get();
    let mut ftp = ftp::FtpServer::new();
    ftp.mount_memory(metadata::MOUNT, metadata.files.clone());
    if let Some(dir) = &setup.log_dir {
        ftp.mount_logs("log", dir.clone());
    }
    if let Some(dir) = &setup.state_dir {
        let files = dir.join("files");
        match std::fs::create_dir_all(&files) {
            Ok(()) => ftp.mount_writable("files", files),
            Err(e) => tracing::error!("MAVLink FTP: {}: {e} (no /files)", files.display()),
        }
    }
    Arc::new_cyclic(|me| Shared {
        me: me.clone(),
        params: Mutex::new(store),
        param_saver,
        mission_saver,
        log_dir: setup.log_dir.clone(),
        log_stream: Mutex::new(None),
        state_dir: setup.state_dir.clone(),
        missions: Mutex::new(missions),
        gimbal: Mutex::new(gimbal::GimbalControl::default()),
        requests,
        snapshot,
        joint_travel: setup.joint_travel,
        started: tokio::time::Instant::now(),
        identity: setup.identity,
        system_id: setup.system_id,
        links: std::sync::OnceLock::new(),
        routes: Mutex::new(Vec::new()),
        gcs_heard: Mutex::new(None),
        signing: setup.signing.clone(),
        flight_failure: Mutex::new(None),
        offboard_stream: Mutex::new(None),
        param_changes: Mutex::new((0, std::collections::VecDeque::new())),
        shell: Mutex::new(shell::ShellInput::default()),
        calibrating: std::sync::atomic::AtomicBool::new(false),
        ftp: Mutex::new(ftp),
        metadata,
    })
}
impl Shared {
    /// This state as the tasks that outlive a message's handling hold it (a calibration).
    pub(in crate::link) fn arc(&self) -> Option<Arc<Shared>> {
        self.me.upgrade()
    }

    /// Sets parameter `name` to `value` as a PARAM_SET does (validated by the table, saved,
    /// announced on every link, handed to the flight thread); its index and value, or why not.
    pub(in crate::link) async fn set_param(
        &self,
        name: &str,
        value: f64,
    ) -> Result<(usize, ParamValue), ParamRefusal> {
        let is_int = {
            let store = self.params.lock().unwrap_or_else(|e| e.into_inner());
            store
                .index_of(name)
                .and_then(|i| store.get(i))
                .map(|(_, v)| v.is_int())
                .ok_or(ParamRefusal::DoesNotExist)?
        };
        // As the wire carries it: an INT32 bytewise in the float, a REAL32 as is.
        let wire = if is_int {
            if value.fract() != 0.0 || value < f64::from(i32::MIN) || value > f64::from(i32::MAX) {
                return Err(ParamRefusal::OutOfRange);
            }
            f32::from_bits((value as i32) as u32)
        } else {
            value as f32
        };
        let (index, v) = self
            .params
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .set(name, wire, is_int)?;
        self.param_set(index, v).await;
        Ok((index, v))
    }

    /// What follows a parameter's change in the store, whoever made it (PARAM_SET, the console,
    /// a calibration): saved, announced on every link, handed to the flight thread.
    pub(in crate::link) async fn param_set(&self, index: usize, value: ParamValue) {
        self.save_params();
        self.param_changed(index);
        let _ = command::run_request(
            &self.requests,
            Request::Param {
                index,
                value: value.as_f64(),
            },
        )
        .await;
    }

    /// Notes that parameter `index` changed: every link announces it (see `param_changes`).
    pub(in crate::link) fn param_changed(&self, index: usize) {
        let mut c = self.param_changes.lock().unwrap_or_else(|e| e.into_inner());
        c.0 += 1;
        c.1.push_back(index);
        if c.1.len() > super::PARAM_CHANGES_KEPT {
            c.1.pop_front();
        }
    }

    /// The parameters changed since `told` (at most the last kept), and the new count.
    pub(in crate::link) fn param_changes_since(&self, told: u64) -> (Vec<usize>, u64) {
        let c = self.param_changes.lock().unwrap_or_else(|e| e.into_inner());
        let new = (c.0.saturating_sub(told) as usize).min(c.1.len());
        (c.1.iter().skip(c.1.len() - new).copied().collect(), c.0)
    }

    /// A message for us: our system (or all) and the autopilot (or all).
    pub(in crate::link) fn targets_us(&self, system: u8, component: u8) -> bool {
        (system == 0 || system == self.system_id) && (component == 0 || component == COMPONENT_ID)
    }

    /// The latest snapshot (a copy: no lock held).
    pub(in crate::link) fn snap(&self) -> Snapshot {
        *self.snapshot.borrow()
    }

    /// The flight thread has ended or stalled (the watchdog's finding).
    pub(in crate::link) fn flight_failed(&self) -> bool {
        self.flight_failure
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_some()
    }

    /// A STATUSTEXT to every peer of every link.
    pub(in crate::link) async fn tell_all(&self, severity: mav::MavSeverity, text: &str) {
        if let Some(links) = self.links.get() {
            for l in links {
                for m in statustext(severity, text) {
                    l.broadcast(&m).await;
                }
            }
        }
    }
}
impl Shared {
    /// Has the present table saved (when there is a state directory): the saver and the
    /// generation to wait for.
    pub(in crate::link) fn save_params(&self) -> Option<(&crate::persist::Saver, u64)> {
        let saver = self.param_saver.as_ref()?;
        let text = {
            let store = self.params.lock().unwrap_or_else(|e| e.into_inner());
            crate::persist::encode_params(&store)
        };
        Some((saver, saver.save(text)))
    }

    /// Has the mission, fence and rally points saved (when there is a state directory).
    pub(in crate::link) fn save_lists(&self) {
        if let Some(tx) = &self.mission_saver {
            let plan = {
                let m = self.missions.lock().unwrap_or_else(|e| e.into_inner());
                t3_mission::Plan {
                    home: None,
                    mission: m.list(t3_mission::MissionType::Mission).to_vec(),
                    fence: m.list(t3_mission::MissionType::Fence).to_vec(),
                    rally: m.list(t3_mission::MissionType::Rally).to_vec(),
                    speeds: None,
                }
            };
            tx.save(crate::persist::encode_plan(&plan));
        }
    }
}
