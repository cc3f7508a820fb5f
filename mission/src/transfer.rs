//! The vehicle side of the MAVLink mission protocol, sans-IO: mission, fence and rally lists,
//! upload (the vehicle requests each item and re-requests on silence), download (served on
//! request), clear. The caller turns wire messages into calls and [`Outgoing`] into wire
//! messages; time is injected (`now`, s). `R` is the caller's route back to the partner (a link
//! and an address): it is carried, never looked at.

use std::sync::Arc;

use crate::item::{ItemError, MissionItem, MissionType, validate, validate_item};

/// The other end of a transfer (a ground station's system and component ids).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Partner {
    /// System id.
    pub system: u8,
    /// Component id.
    pub component: u8,
}

/// The result a MISSION_ACK carries (`MAV_MISSION_RESULT`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransferResult {
    /// Accepted.
    Accepted,
    /// Generic error.
    Error,
    /// A frame the vehicle does not support.
    UnsupportedFrame,
    /// A command the vehicle does not support.
    Unsupported,
    /// More items than the vehicle can store.
    NoSpace,
    /// A parameter (1–7) out of range.
    InvalidParam(u8),
    /// An item out of sequence, or a request for an item that is not there.
    InvalidSequence,
    /// Another transfer is in progress.
    Denied,
    /// The transfer was given up (the partner went silent).
    OperationCancelled,
}

impl From<&ItemError> for TransferResult {
    fn from(e: &ItemError) -> Self {
        match e {
            ItemError::UnsupportedCommand { .. } => TransferResult::Unsupported,
            ItemError::UnsupportedFrame { .. } => TransferResult::UnsupportedFrame,
            ItemError::BadPosition { .. } => TransferResult::InvalidParam(5),
            ItemError::BadParam { param, .. } => TransferResult::InvalidParam(*param),
            ItemError::JumpToNowhere { .. } => TransferResult::InvalidParam(1),
            ItemError::BadPolygon { .. } => TransferResult::InvalidParam(1),
        }
    }
}

/// What to send.
#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing<R> {
    /// MISSION_REQUEST_INT for item `seq`.
    Request {
        /// Route.
        to: R,
        /// Partner.
        partner: Partner,
        /// List.
        list: MissionType,
        /// Item.
        seq: u16,
    },
    /// MISSION_ITEM_INT.
    Item {
        /// Route.
        to: R,
        /// Partner.
        partner: Partner,
        /// List.
        list: MissionType,
        /// Index.
        seq: u16,
        /// The item.
        item: MissionItem,
    },
    /// MISSION_COUNT.
    Count {
        /// Route.
        to: R,
        /// Partner.
        partner: Partner,
        /// List.
        list: MissionType,
        /// Items.
        count: u16,
        /// The list's id (MISSION_COUNT.opaque_id).
        id: u32,
    },
    /// MISSION_ACK.
    Ack {
        /// Route.
        to: R,
        /// Partner.
        partner: Partner,
        /// List.
        list: MissionType,
        /// Result.
        result: TransferResult,
        /// The list's id after the transfer.
        id: u32,
    },
}

#[derive(Debug, Clone)]
struct Upload<R> {
    to: R,
    partner: Partner,
    list: MissionType,
    count: u16,
    items: Vec<MissionItem>,
    last_sent: f64,
    retries: u32,
}

/// Seconds of silence before an item is requested again (PX4: 0.25 s).
pub const RETRY_INTERVAL: f64 = 0.25;
/// Requests of one item before the upload is given up.
pub const MAX_RETRIES: u32 = 10;

/// The stored lists and the upload in progress.
#[derive(Debug, Clone)]
pub struct MissionServer<R> {
    lists: [Arc<[MissionItem]>; 3],
    ids: [u32; 3],
    upload: Option<Upload<R>>,
    /// The last completed upload, to answer a repeated last item (the ACK was lost).
    completed: Option<(Partner, MissionType, u16)>,
    changed: [bool; 3],
    max_items: u16,
}

impl<R: Clone> Default for MissionServer<R> {
    fn default() -> Self {
        Self::new(1000)
    }
}

impl<R: Clone> MissionServer<R> {
    /// Empty lists, at most `max_items` items each.
    pub fn new(max_items: u16) -> Self {
        let empty: Arc<[MissionItem]> = Arc::from(Vec::new());
        Self {
            lists: [empty.clone(), empty.clone(), empty],
            ids: [0; 3],
            upload: None,
            completed: None,
            changed: [false; 3],
            max_items,
        }
    }

    /// A stored list.
    pub fn list(&self, list: MissionType) -> Arc<[MissionItem]> {
        self.lists[list.index()].clone()
    }

    /// A list's id: changes with every accepted upload or clear.
    pub fn id(&self, list: MissionType) -> u32 {
        self.ids[list.index()]
    }

    /// Replaces a list directly (a plan file, storage), validated.
    pub fn set_list(
        &mut self,
        list: MissionType,
        items: Vec<MissionItem>,
    ) -> Result<(), ItemError> {
        validate(list, &items)?;
        self.commit(list, items);
        Ok(())
    }

    /// An upload is in progress.
    pub fn uploading(&self) -> bool {
        self.upload.is_some()
    }

    /// Whether a list changed since the last [`take_changed`](Self::take_changed).
    pub fn has_changes(&self) -> bool {
        self.changed.iter().any(|&c| c)
    }

    /// The lists changed since the last call (accepted uploads and clears).
    pub fn take_changed(&mut self) -> Vec<MissionType> {
        let out = MissionType::ALL
            .into_iter()
            .filter(|t| self.changed[t.index()])
            .collect();
        self.changed = [false; 3];
        out
    }

    fn commit(&mut self, list: MissionType, items: Vec<MissionItem>) {
        let i = list.index();
        self.lists[i] = Arc::from(items);
        self.ids[i] = self.ids[i].wrapping_add(1);
        self.changed[i] = true;
    }

    fn ack(
        &self,
        to: R,
        partner: Partner,
        list: MissionType,
        result: TransferResult,
    ) -> Outgoing<R> {
        Outgoing::Ack {
            to,
            partner,
            list,
            result,
            id: self.id(list),
        }
    }

    /// MISSION_COUNT: the partner starts an upload.
    pub fn on_count(
        &mut self,
        now: f64,
        to: R,
        partner: Partner,
        list: MissionType,
        count: u16,
    ) -> Vec<Outgoing<R>> {
        if let Some(u) = &self.upload
            && u.partner != partner
        {
            return vec![self.ack(to, partner, list, TransferResult::Denied)];
        }
        self.upload = None;
        if count > self.max_items {
            return vec![self.ack(to, partner, list, TransferResult::NoSpace)];
        }
        if count == 0 {
            self.commit(list, Vec::new());
            self.completed = None;
            return vec![self.ack(to, partner, list, TransferResult::Accepted)];
        }
        self.upload = Some(Upload {
            to: to.clone(),
            partner,
            list,
            count,
            items: Vec::with_capacity(usize::from(count)),
            last_sent: now,
            retries: 0,
        });
        vec![Outgoing::Request {
            to,
            partner,
            list,
            seq: 0,
        }]
    }

    /// MISSION_ITEM_INT (or MISSION_ITEM converted) of an upload.
    pub fn on_item(
        &mut self,
        now: f64,
        to: R,
        partner: Partner,
        list: MissionType,
        seq: u16,
        item: MissionItem,
    ) -> Vec<Outgoing<R>> {
        let Some(u) = self
            .upload
            .as_mut()
            .filter(|u| u.partner == partner && u.list == list)
        else {
            // The last item again: our ACK was lost; acknowledge again.
            if self.completed == Some((partner, list, seq)) {
                return vec![self.ack(to, partner, list, TransferResult::Accepted)];
            }
            return Vec::new();
        };
        let next = u.items.len() as u16;
        if seq < next {
            return Vec::new(); // a duplicate of an item we have
        }
        if seq > next {
            u.last_sent = now;
            return vec![Outgoing::Request {
                to,
                partner,
                list,
                seq: next,
            }];
        }
        if let Err(e) = validate_item(list, seq, &item) {
            self.upload = None;
            return vec![self.ack(to, partner, list, (&e).into())];
        }
        u.items.push(item);
        u.retries = 0;
        u.last_sent = now;
        if u.items.len() < usize::from(u.count) {
            return vec![Outgoing::Request {
                to,
                partner,
                list,
                seq: next + 1,
            }];
        }
        let Some(done) = self.upload.take() else {
            return Vec::new();
        };
        if let Err(e) = validate(list, &done.items) {
            return vec![self.ack(to, partner, list, (&e).into())];
        }
        self.completed = Some((partner, list, done.count - 1));
        self.commit(list, done.items);
        vec![self.ack(to, partner, list, TransferResult::Accepted)]
    }

    /// MISSION_REQUEST_LIST: the partner starts a download.
    pub fn on_request_list(&self, to: R, partner: Partner, list: MissionType) -> Vec<Outgoing<R>> {
        vec![Outgoing::Count {
            to,
            partner,
            list,
            count: self.lists[list.index()].len() as u16,
            id: self.id(list),
        }]
    }

    /// MISSION_REQUEST_INT of a download.
    pub fn on_request(
        &self,
        to: R,
        partner: Partner,
        list: MissionType,
        seq: u16,
    ) -> Vec<Outgoing<R>> {
        match self.lists[list.index()].get(usize::from(seq)) {
            Some(item) => vec![Outgoing::Item {
                to,
                partner,
                list,
                seq,
                item: *item,
            }],
            None => vec![self.ack(to, partner, list, TransferResult::InvalidSequence)],
        }
    }

    /// MISSION_CLEAR_ALL (`list` `None`: all three).
    pub fn on_clear(
        &mut self,
        to: R,
        partner: Partner,
        list: Option<MissionType>,
    ) -> Vec<Outgoing<R>> {
        let lists: Vec<MissionType> = match list {
            Some(l) => vec![l],
            None => MissionType::ALL.to_vec(),
        };
        if let Some(u) = &self.upload
            && lists.contains(&u.list)
        {
            self.upload = None;
        }
        for l in &lists {
            self.commit(*l, Vec::new());
        }
        self.completed = None;
        vec![self.ack(
            to,
            partner,
            list.unwrap_or(MissionType::Mission),
            TransferResult::Accepted,
        )]
    }

    /// Re-requests after silence, and gives an upload up after [`MAX_RETRIES`].
    pub fn poll(&mut self, now: f64) -> Vec<Outgoing<R>> {
        let Some(u) = self.upload.as_mut() else {
            return Vec::new();
        };
        if now - u.last_sent < RETRY_INTERVAL {
            return Vec::new();
        }
        u.retries += 1;
        u.last_sent = now;
        if u.retries > MAX_RETRIES {
            let u = self.upload.take();
            return u
                .map(|u| self.ack(u.to, u.partner, u.list, TransferResult::OperationCancelled))
                .into_iter()
                .collect();
        }
        vec![Outgoing::Request {
            to: u.to.clone(),
            partner: u.partner,
            list: u.list,
            seq: u.items.len() as u16,
        }]
    }
}
