//! Reliability tests, one binary: the fuzz corpus replayed, a short soak, entity churn. Warnings
//! are captured by a global log layer (so this binary's tests take turns: see [`serial`]).

mod churn;
mod corpus;
mod soak;

use std::sync::{Mutex, MutexGuard, Once};

use bevy::log::tracing::{self, Event, Level, Subscriber, field};
use bevy::log::tracing_subscriber::layer::{Context, Layer};
use bevy::log::tracing_subscriber::prelude::*;
use bevy::log::tracing_subscriber::registry::Registry;
use ik_reliability::alloc::CountingAllocator;

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

/// Warnings and errors logged so far, from every thread.
static WARNINGS: Mutex<Vec<String>> = Mutex::new(Vec::new());
static SERIAL: Mutex<()> = Mutex::new(());
static INSTALL: Once = Once::new();

struct Capture;

struct Message(String);

impl field::Visit for Message {
    fn record_debug(&mut self, field: &field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

impl<S: Subscriber> Layer<S> for Capture {
    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        if *event.metadata().level() <= Level::WARN {
            let mut message = Message(String::new());
            event.record(&mut message);
            WARNINGS
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(message.0);
        }
    }
}

/// Takes this binary's turn (the log capture and the allocator count are process-wide) and
/// clears the captured warnings.
pub fn serial() -> MutexGuard<'static, ()> {
    INSTALL.call_once(|| {
        tracing::subscriber::set_global_default(Registry::default().with(Capture))
            .expect("no other subscriber in this binary");
    });
    let guard = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    take_warnings();
    guard
}

/// The warnings logged since the last call.
pub fn take_warnings() -> Vec<String> {
    std::mem::take(&mut *WARNINGS.lock().unwrap_or_else(|e| e.into_inner()))
}
