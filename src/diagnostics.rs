//! Bevy diagnostics for tubes: step time, awake and sleeping tubes.
//!
//! Add [`TubeDiagnosticsPlugin`] next to [`TubePlugin`](crate::TubePlugin);
//! the measurements then show in `LogDiagnosticsPlugin` and any overlay that
//! reads the `DiagnosticsStore`. With the `collision` feature,
//! [`TUBE_CONTACTS`] counts the contacts that pushed.

use bevy::diagnostic::{Diagnostic, DiagnosticPath, Diagnostics, RegisterDiagnostic};
use bevy::platform::time::Instant;
use bevy::prelude::*;

use crate::{TubeBody, TubeSet, TubeSettings, TubeSleep};

/// Wall time of the `TubeSet::Step` phase of one fixed step, all tubes \[ms\].
pub const TUBE_STEP_TIME: DiagnosticPath = DiagnosticPath::const_new("tube/step_time");
/// Tubes that stepped in the last fixed step.
pub const TUBES_AWAKE: DiagnosticPath = DiagnosticPath::const_new("tube/awake");
/// Tubes asleep (costing nothing) in the last fixed step.
pub const TUBES_SLEEPING: DiagnosticPath = DiagnosticPath::const_new("tube/sleeping");
/// Active contacts (sections pushed out of a collider) in the last fixed
/// step, all tubes (feature `collision`).
pub const TUBE_CONTACTS: DiagnosticPath = DiagnosticPath::const_new("tube/contacts");

/// Registers and measures the tube diagnostics (see the module docs).
pub struct TubeDiagnosticsPlugin;

/// When the current `TubeSet::Step` began.
#[derive(Resource, Default)]
struct StepClock(Option<Instant>);

impl Plugin for TubeDiagnosticsPlugin {
    fn build(&self, app: &mut App) {
        let schedule = app
            .world()
            .get_resource::<TubeSettings>()
            .map(|s| s.schedule)
            .expect("add TubePlugin before TubeDiagnosticsPlugin");
        #[cfg(feature = "collision")]
        app.register_diagnostic(Diagnostic::new(TUBE_CONTACTS));
        app.register_diagnostic(Diagnostic::new(TUBE_STEP_TIME).with_suffix(" ms"))
            .register_diagnostic(Diagnostic::new(TUBES_AWAKE))
            .register_diagnostic(Diagnostic::new(TUBES_SLEEPING))
            .init_resource::<StepClock>()
            .add_systems(
                schedule,
                (
                    start_clock.after(TubeSet::Prepare).before(TubeSet::Step),
                    measure.after(TubeSet::Step).before(TubeSet::Writeback),
                ),
            );
    }
}

fn start_clock(mut clock: ResMut<StepClock>) {
    clock.0 = Some(Instant::now());
}

#[cfg(feature = "collision")]
type Contacts<'w, 's> = Query<'w, 's, &'static crate::TubeContacts>;
#[cfg(not(feature = "collision"))]
type Contacts<'w, 's> = Query<'w, 's, ()>;

fn measure(
    mut clock: ResMut<StepClock>,
    tubes: Query<&TubeSleep, With<TubeBody>>,
    contacts: Contacts,
    mut diagnostics: Diagnostics,
) {
    if let Some(t0) = clock.0.take() {
        diagnostics.add_measurement(&TUBE_STEP_TIME, || t0.elapsed().as_secs_f64() * 1e3);
    }
    let sleeping = tubes.iter().filter(|s| s.sleeping).count();
    let total = tubes.iter().count();
    diagnostics.add_measurement(&TUBES_AWAKE, || (total - sleeping) as f64);
    diagnostics.add_measurement(&TUBES_SLEEPING, || sleeping as f64);
    #[cfg(feature = "collision")]
    diagnostics.add_measurement(&TUBE_CONTACTS, || {
        contacts.iter().map(|c| c.active).sum::<usize>() as f64
    });
    #[cfg(not(feature = "collision"))]
    let _ = contacts;
}
