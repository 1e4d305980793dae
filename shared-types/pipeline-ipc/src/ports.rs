//! Port pairs: a [`Sender`] publishes a payload and then notifies the service's event, a
//! [`Receiver`] owns a subscriber and a listener on that event, so a process can sleep in a
//! WaitSet (attach the receiver) or busy-poll [`Receiver::receive`]; a [`Poller`] is a subscriber
//! alone, for a reader that only polls.
//!
//! Both pairs are generic over the payload `P` and the user header `H`: a fixed-size payload is
//! `Sender<P>` / `Receiver<P>` (no header), a header + slice payload is `Sender<[T], H>` /
//! `Receiver<[T], H>` (`crate::slices` adds its sending and receiving). The ports are created
//! here alone, with the same settings for both; only opening the service and the publisher's memory layout differ
//! ([`PayloadLayout`]).
//!
//! # Example
//!
//! A radar sample from a [`Sender`] to a [`Receiver`] and a [`Poller`] of the same run, in one
//! process; once the node and its ports are dropped the run leaves no service behind:
//!
//! ```
//! use pipeline_ipc::housekeeping::{list_services, quiet_iceoryx_logs};
//! use pipeline_ipc::ports::{Poller, Receiver, Sender};
//! use pipeline_ipc::services::{self, RunId};
//! use wire::payload::{RadarSample, RADAR_VALID};
//!
//! # fn main() -> Result<(), pipeline_ipc::IpcError> {
//! quiet_iceoryx_logs();
//! let run = RunId::new(&format!("doc-ports-{}", std::process::id()))?;
//! {
//!     let node = services::create_node(&run, "doc")?;
//!     let radar = services::radar_service(&node, &run)?;
//!     let events = services::event_service(&node, &run, services::RADAR)?;
//!     let rx = Receiver::new(&radar, &events)?;
//!     let poller = Poller::new(&radar)?;
//!     let tx = Sender::new(&radar, &events)?;
//!     let sample = RadarSample {
//!         seq: 7,
//!         t_sim_s: 0.007,
//!         x_m: 1.5,
//!         y_m: -2.0,
//!         flags: RADAR_VALID,
//!         ..RadarSample::default()
//!     };
//!     tx.send(sample)?;
//!     rx.clear_events()?;
//!     assert_eq!(rx.receive()?, Some(sample));
//!     assert_eq!(rx.receive()?, None);
//!     assert_eq!(poller.receive()?, Some(sample));
//! }
//! assert!(list_services(&run)?.is_empty());
//! # Ok(())
//! # }
//! ```

use std::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe as publish_subscribe_builder;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError as OpenOrCreateError;
use iceoryx2::service::port_factory::publisher::PortFactoryPublisher;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::IpcError;

/// The builder of a publish-subscribe service of payload `P` and user header `H`.
pub type ServiceBuilder<P, H> = publish_subscribe_builder::Builder<P, H, ipc::Service>;
/// The publisher builder of a service of payload `P` and user header `H`.
pub type PublisherBuilder<'f, P, H> = PortFactoryPublisher<'f, ipc::Service, P, H>;

/// What differs between a fixed-size payload `P` and a slice payload `[T]` in iceoryx2's
/// builders (each has its own inherent method there): opening the service, and the publisher's
/// shared memory (nothing to set for a fixed size; the initial room and growth of a slice, see
/// `crate::slices`).
pub trait PayloadLayout: IceoryxSend + Debug + 'static {
    /// Opens (or creates) the service of `builder`.
    fn open_or_create<H: ZeroCopySend + Debug + 'static>(
        builder: ServiceBuilder<Self, H>,
    ) -> Result<publish_subscribe::PortFactory<ipc::Service, Self, H>, OpenOrCreateError>;

    /// Sets the publisher's shared memory for this payload (nothing for a fixed size).
    fn layout_publisher<'f, H: ZeroCopySend + Debug + 'static>(
        builder: PublisherBuilder<'f, Self, H>,
    ) -> PublisherBuilder<'f, Self, H>;
}

impl<P: ZeroCopySend + Debug + Copy + 'static> PayloadLayout for P {
    fn open_or_create<H: ZeroCopySend + Debug + 'static>(
        builder: ServiceBuilder<Self, H>,
    ) -> Result<publish_subscribe::PortFactory<ipc::Service, Self, H>, OpenOrCreateError> {
        builder.open_or_create()
    }

    fn layout_publisher<'f, H: ZeroCopySend + Debug + 'static>(
        builder: PublisherBuilder<'f, Self, H>,
    ) -> PublisherBuilder<'f, Self, H> {
        builder
    }
}

/// Publisher + notifier of one service. Never blocks: the publisher discards a sample for a
/// subscriber whose buffer is full (and safe overflow drops the oldest one there).
#[derive(Debug)]
pub struct Sender<P: IceoryxSend + Debug + ?Sized + 'static, H: ZeroCopySend + Debug + 'static = ()>
{
    publisher: Publisher<ipc::Service, P, H>,
    notifier: Notifier<ipc::Service>,
}

impl<P: PayloadLayout + ?Sized, H: ZeroCopySend + Debug + 'static> Sender<P, H> {
    /// The publisher and notifier of `service` and its event service `events` (the publisher discards data for a full subscriber and lends at most 2 samples at once).
    pub fn new(
        service: &publish_subscribe::PortFactory<ipc::Service, P, H>,
        events: &event::PortFactory<ipc::Service>,
    ) -> Result<Self, IpcError> {
        let name = service.name().as_str().to_string();
        let builder = service
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .max_loaned_samples(2);
        let publisher = P::layout_publisher(builder)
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

    pub(crate) fn publisher(&self) -> &Publisher<ipc::Service, P, H> {
        &self.publisher
    }

    /// Wakes the listeners (after a sample was sent).
    pub(crate) fn notify(&self) -> Result<(), IpcError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| IpcError::ipc("notify", "event", e))
    }
}

impl<P: ZeroCopySend + Debug + Copy + 'static> Sender<P> {
    /// Publishes `value` (written once into shared memory) and wakes the listeners.
    pub fn send(&self, value: P) -> Result<(), IpcError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| IpcError::ipc("loan", "sample", e))?;
        sample
            .write_payload(value)
            .send()
            .map_err(|e| IpcError::ipc("send", "sample", e))?;
        self.notify()
    }

    /// Publishes without notifying (busy-polling receivers do not need the wake-up).
    pub fn send_silent(&self, value: P) -> Result<(), IpcError> {
        self.publisher
            .send_copy(value)
            .map(|_| ())
            .map_err(|e| IpcError::ipc("send", "sample", e))
    }
}

/// Subscriber + listener of one service.
#[derive(Debug)]
pub struct Receiver<
    P: IceoryxSend + Debug + ?Sized + 'static,
    H: ZeroCopySend + Debug + 'static = (),
> {
    subscriber: Subscriber<ipc::Service, P, H>,
    listener: Listener<ipc::Service>,
}

impl<P: IceoryxSend + Debug + ?Sized + 'static, H: ZeroCopySend + Debug + 'static> Receiver<P, H> {
    /// The listener and subscriber of `service` and its event service `events` (the listener first, so that a sample published in between is still announced).
    pub fn new(
        service: &publish_subscribe::PortFactory<ipc::Service, P, H>,
        events: &event::PortFactory<ipc::Service>,
    ) -> Result<Self, IpcError> {
        let name = service.name().as_str().to_string();
        // The listener first: a sample published between the two creations is still announced.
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

    pub(crate) fn subscriber(&self) -> &Subscriber<ipc::Service, P, H> {
        &self.subscriber
    }

    /// Consumes pending event notifications (call after a WaitSet wake-up, before draining).
    pub fn clear_events(&self) -> Result<(), IpcError> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| IpcError::ipc("listener try_wait", "event", e))
    }

    /// The listener, to attach to a WaitSet of the caller's own.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }
}

impl<P: ZeroCopySend + Debug + Copy + 'static> Receiver<P> {
    /// Takes one sample (a copy of the payload) if there is one. Never blocks.
    pub fn receive(&self) -> Result<Option<P>, IpcError> {
        receive_copy(&self.subscriber)
    }
}

impl<P: IceoryxSend + Debug + ?Sized + 'static, H: ZeroCopySend + Debug + 'static>
    FileDescriptorBased for Receiver<P, H>
{
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl<P: IceoryxSend + Debug + ?Sized + 'static, H: ZeroCopySend + Debug + 'static>
    SynchronousMultiplexing for Receiver<P, H>
{
}

/// A subscriber without a listener, for a reader that polls (its publisher's notify then costs
/// nothing for it: one notification syscall fewer per sample for the others).
#[derive(Debug)]
pub struct Poller<P: ZeroCopySend + Debug + Copy + 'static> {
    subscriber: Subscriber<ipc::Service, P, ()>,
}

impl<P: ZeroCopySend + Debug + Copy + 'static> Poller<P> {
    /// A subscriber of `service`.
    pub fn new(
        service: &publish_subscribe::PortFactory<ipc::Service, P, ()>,
    ) -> Result<Self, IpcError> {
        let name = service.name().as_str().to_string();
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| IpcError::ipc("create subscriber", &name, e))?;
        Ok(Self { subscriber })
    }

    /// Takes one sample (a copy of the payload) if there is one. Never blocks.
    pub fn receive(&self) -> Result<Option<P>, IpcError> {
        receive_copy(&self.subscriber)
    }
}

/// One sample of a fixed-size payload, copied out, if there is one.
fn receive_copy<P: ZeroCopySend + Debug + Copy + 'static>(
    subscriber: &Subscriber<ipc::Service, P, ()>,
) -> Result<Option<P>, IpcError> {
    match subscriber.receive() {
        Ok(sample) => Ok(sample.map(|s| *s.payload())),
        Err(e) => Err(IpcError::ipc("receive", "sample", e)),
    }
}
