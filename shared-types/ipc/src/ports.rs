//! Port pairs: a [`Sender`] publishes a payload and then notifies the service's event, a
//! [`Receiver`] owns a subscriber and a listener on that event, so a process can sleep in a
//! WaitSet (attach the receiver) or busy-poll [`Receiver::receive`]; a [`Poller`] is a subscriber
//! alone, for a reader that only polls.

use std::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::IpcError;

/// Publisher + notifier of one service. Never blocks: the publisher discards a sample for a
/// subscriber whose buffer is full (and safe overflow drops the oldest one there).
#[derive(Debug)]
pub struct Sender<P: ZeroCopySend + Debug + Copy + 'static> {
    publisher: Publisher<ipc::Service, P, ()>,
    notifier: Notifier<ipc::Service>,
}

impl<P: ZeroCopySend + Debug + Copy + 'static> Sender<P> {
    pub fn new(
        service: &publish_subscribe::PortFactory<ipc::Service, P, ()>,
        events: &event::PortFactory<ipc::Service>,
    ) -> Result<Self, IpcError> {
        let name = service.name().as_str().to_string();
        let publisher = service
            .publisher_builder()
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
        self.notifier
            .notify()
            .map_err(|e| IpcError::ipc("notify", "event", e))?;
        Ok(())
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
pub struct Receiver<P: ZeroCopySend + Debug + Copy + 'static> {
    subscriber: Subscriber<ipc::Service, P, ()>,
    listener: Listener<ipc::Service>,
}

impl<P: ZeroCopySend + Debug + Copy + 'static> Receiver<P> {
    pub fn new(
        service: &publish_subscribe::PortFactory<ipc::Service, P, ()>,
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

    /// Takes one sample (a copy of the payload) if there is one. Never blocks.
    pub fn receive(&self) -> Result<Option<P>, IpcError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::ipc("receive", "sample", e)),
        }
    }

    /// Consumes pending event notifications (call after a WaitSet wake-up, before draining).
    pub fn clear_events(&self) -> Result<(), IpcError> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| IpcError::ipc("listener try_wait", "event", e))
    }

    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }
}

/// A subscriber without a listener, for a reader that polls (its publisher's notify then costs
/// nothing for it: one notification syscall fewer per sample for the others).
#[derive(Debug)]
pub struct Poller<P: ZeroCopySend + Debug + Copy + 'static> {
    subscriber: Subscriber<ipc::Service, P, ()>,
}

impl<P: ZeroCopySend + Debug + Copy + 'static> Poller<P> {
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
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(IpcError::ipc("receive", "sample", e)),
        }
    }
}

impl<P: ZeroCopySend + Debug + Copy + 'static> FileDescriptorBased for Receiver<P> {
    fn file_descriptor(&self) -> &FileDescriptor {
        self.listener.file_descriptor()
    }
}

impl<P: ZeroCopySend + Debug + Copy + 'static> SynchronousMultiplexing for Receiver<P> {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::housekeeping::list_services;
    use crate::services::{self, RunId};
    use shared_types::payload::{RadarSample, RADAR_VALID};

    #[test]
    fn a_sample_crosses_and_the_run_leaves_no_service_behind() {
        let run = RunId::new(&format!("unit-{}", std::process::id())).unwrap();
        {
            let node = services::create_node(&run, "test").unwrap();
            let radar = services::radar_service(&node, &run).unwrap();
            let events = services::event_service(&node, &run, services::RADAR).unwrap();
            let rx = Receiver::new(&radar, &events).unwrap();
            let tx = Sender::new(&radar, &events).unwrap();
            let sample = RadarSample {
                seq: 7,
                t_sim_s: 0.007,
                publish_ns: 1,
                x_m: 1.5,
                y_m: -2.0,
                flags: RADAR_VALID,
                _pad: 0,
            };
            tx.send(sample).unwrap();
            rx.clear_events().unwrap();
            assert_eq!(rx.receive().unwrap(), Some(sample));
            assert_eq!(rx.receive().unwrap(), None);
            let poller = Poller::new(&radar).unwrap();
            tx.send(sample).unwrap();
            assert_eq!(poller.receive().unwrap(), Some(sample));
            assert_eq!(rx.receive().unwrap(), Some(sample));
            assert_eq!(
                list_services(&run).unwrap(),
                vec!["ycoo/".to_string() + run.as_str() + "/radar"]
            );
        }
        assert!(list_services(&run).unwrap().is_empty());
    }
}
