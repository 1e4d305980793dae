//! Variable-length samples (a multi-target scan, a truth scan, a track list): a `#[repr(C)]`
//! user header plus a slice of `#[repr(C)]` elements, zero-copy. The publisher starts with room
//! for [`INITIAL_SLICE_LEN`] elements and grows its shared memory by powers of two when a sample
//! needs more (iceoryx2's allocation strategy); a sample larger than [`MAX_SLICE_LEN`] carries the
//! first `MAX_SLICE_LEN` elements and the caller counts the rest in its header (overflow), so a
//! big scan is never a crash.

use std::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::IpcError;

/// Elements a publisher has room for at start.
pub const INITIAL_SLICE_LEN: usize = 1024;
/// Most elements one sample carries (a 10 000-vehicle scene with clutter fits).
pub const MAX_SLICE_LEN: usize = 1 << 16;

/// The service of a header + slice payload.
pub type SliceService<T, H> = publish_subscribe::PortFactory<ipc::Service, [T], H>;

/// Publisher + notifier of a slice service.
#[derive(Debug)]
pub struct SliceSender<
    T: ZeroCopySend + Debug + Copy + 'static,
    H: ZeroCopySend + Debug + Copy + 'static,
> {
    publisher: Publisher<ipc::Service, [T], H>,
    notifier: Notifier<ipc::Service>,
}

impl<
        T: ZeroCopySend + Debug + Copy + 'static,
        H: ZeroCopySend + Debug + Copy + Default + 'static,
    > SliceSender<T, H>
{
    pub fn new(
        service: &SliceService<T, H>,
        events: &event::PortFactory<ipc::Service>,
    ) -> Result<Self, IpcError> {
        let name = service.name().as_str().to_string();
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(INITIAL_SLICE_LEN)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .max_loaned_samples(2)
            .create()
            .map_err(|e| IpcError::ipc("create publisher", &name, e))?;
        let notifier = events
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::ipc("create notifier", &name, e))?;
        Ok(Self {
            publisher,
            notifier,
        })
    }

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
            .publisher
            .loan_slice_uninit(len)
            .map_err(|e| IpcError::ipc("loan", "slice", e))?;
        *sample.user_header_mut() = header(len);
        sample
            .write_from_fn(item)
            .send()
            .map_err(|e| IpcError::ipc("send", "slice", e))?;
        self.notifier
            .notify()
            .map_err(|e| IpcError::ipc("notify", "event", e))?;
        Ok(())
    }
}

/// Subscriber + listener of a slice service.
#[derive(Debug)]
pub struct SliceReceiver<
    T: ZeroCopySend + Debug + Copy + 'static,
    H: ZeroCopySend + Debug + Copy + 'static,
> {
    subscriber: Subscriber<ipc::Service, [T], H>,
    listener: Listener<ipc::Service>,
}

impl<T: ZeroCopySend + Debug + Copy + 'static, H: ZeroCopySend + Debug + Copy + 'static>
    SliceReceiver<T, H>
{
    pub fn new(
        service: &SliceService<T, H>,
        events: &event::PortFactory<ipc::Service>,
    ) -> Result<Self, IpcError> {
        let name = service.name().as_str().to_string();
        let listener = events
            .listener_builder()
            .create()
            .map_err(|e| IpcError::ipc("create listener", &name, e))?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError::ipc("create subscriber", &name, e))?;
        Ok(Self {
            subscriber,
            listener,
        })
    }

    /// Hands the next sample's header and elements (in shared memory, not copied) to `read`, if
    /// there is a sample. Never blocks.
    pub fn receive_with<R>(&self, read: impl FnOnce(&H, &[T]) -> R) -> Result<Option<R>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(read(sample.user_header(), sample.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::ipc("receive", "slice", e)),
        }
    }

    /// Consumes pending event notifications.
    pub fn clear_events(&self) -> Result<(), IpcError> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| IpcError::ipc("listener try_wait", "event", e))
    }
}

impl<T: ZeroCopySend + Debug + Copy + 'static, H: ZeroCopySend + Debug + Copy + 'static>
    FileDescriptorBased for SliceReceiver<T, H>
{
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl<T: ZeroCopySend + Debug + Copy + 'static, H: ZeroCopySend + Debug + Copy + 'static>
    SynchronousMultiplexing for SliceReceiver<T, H>
{
}
