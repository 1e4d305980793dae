//! Variable-length samples (a multi-target scan, a truth scan, a track list): a `#[repr(C)]`
//! user header plus a slice of `#[repr(C)]` elements, zero-copy. The publisher starts with room
//! for [`INITIAL_SLICE_LEN`] elements and grows its shared memory by powers of two when a sample
//! needs more (iceoryx2's allocation strategy); a sample larger than [`MAX_SLICE_LEN`] carries the
//! first `MAX_SLICE_LEN` elements and the caller counts the rest in its header (overflow), so a
//! big scan is never a crash.
//!
//! The ports are the ones of [`crate::ports`] with a slice payload; this module adds the slice
//! layout of the publisher, sending a header + slice and reading one in place.

use std::fmt::Debug;

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError as OpenOrCreateError;

use crate::ports::{PayloadLayout, PublisherBuilder, Receiver, Sender, ServiceBuilder};
use crate::IpcError;

/// Elements a publisher has room for at start.
pub const INITIAL_SLICE_LEN: usize = 1024;
/// Most elements one sample carries (a 10 000-vehicle scene with clutter fits).
pub const MAX_SLICE_LEN: usize = 1 << 16;

/// The service of a header + slice payload.
pub type SliceService<T, H> = publish_subscribe::PortFactory<ipc::Service, [T], H>;

/// Publisher + notifier of a slice service.
pub type SliceSender<T, H> = Sender<[T], H>;

/// Subscriber + listener of a slice service.
pub type SliceReceiver<T, H> = Receiver<[T], H>;

impl<T: ZeroCopySend + Debug + Copy + 'static> PayloadLayout for [T] {
    fn open_or_create<H: ZeroCopySend + Debug + 'static>(
        builder: ServiceBuilder<Self, H>,
    ) -> Result<SliceService<T, H>, OpenOrCreateError> {
        builder.open_or_create()
    }

    fn layout_publisher<'f, H: ZeroCopySend + Debug + 'static>(
        builder: PublisherBuilder<'f, Self, H>,
    ) -> PublisherBuilder<'f, Self, H> {
        builder
            .initial_max_slice_len(INITIAL_SLICE_LEN)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
    }
}

impl<
        T: ZeroCopySend + Debug + Copy + 'static,
        H: ZeroCopySend + Debug + Copy + Default + 'static,
    > Sender<[T], H>
{
    /// Publishes `header` and the first [`MAX_SLICE_LEN`] of `items`; returns how many items did
    /// not fit (the caller records them in the header it passes; see [`SliceSender::send_with`]).
    pub fn send(&self, header: H, items: &[T]) -> Result<usize, IpcError> {
        let n = items.len().min(MAX_SLICE_LEN);
        self.send_with(n, |_| header, |i| items[i])?;
        Ok(items.len() - n)
    }

    /// Publishes a sample of `len` (at most [`MAX_SLICE_LEN`]) elements written by `item(i)`,
    /// with the header `header(len)`, and wakes the listeners.
    pub fn send_with(
        &self,
        len: usize,
        header: impl FnOnce(usize) -> H,
        item: impl FnMut(usize) -> T,
    ) -> Result<(), IpcError> {
        let len = len.min(MAX_SLICE_LEN);
        let mut sample = self
            .publisher()
            .loan_slice_uninit(len)
            .map_err(|e| IpcError::ipc("loan", "slice", e))?;
        *sample.user_header_mut() = header(len);
        sample
            .write_from_fn(item)
            .send()
            .map_err(|e| IpcError::ipc("send", "slice", e))?;
        self.notify()
    }
}

impl<T: ZeroCopySend + Debug + Copy + 'static, H: ZeroCopySend + Debug + Copy + 'static>
    Receiver<[T], H>
{
    /// Hands the next sample's header and elements (in shared memory, not copied) to `read`, if
    /// there is a sample. Never blocks.
    pub fn receive_with<R>(&self, read: impl FnOnce(&H, &[T]) -> R) -> Result<Option<R>, IpcError> {
        match self.subscriber().receive() {
            Ok(Some(sample)) => Ok(Some(read(sample.user_header(), sample.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::ipc("receive", "slice", e)),
        }
    }
}
