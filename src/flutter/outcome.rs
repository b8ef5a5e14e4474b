//! The constant-density sweep of one method: the state space (fit, sweep, check against p-k,
//! the closed loop), p-k, or the flutter determinant, as one [`MethodOutcome`].

use super::closed_loop::{closed_loop, ClosedLoop, ClosedLoopSettings};
use super::{During, FlutterError};
use crate::case::spec::RfaSpec;
use crate::case::{Case, LinearModel};
use crate::stability::check::{statespace_against_pk, PkComparison};
use crate::stability::determinant::{determinant_flutter, DeterminantSettings};
use crate::stability::divergence::divergence_speeds;
use crate::stability::eigenvector::{
    flutter_eigenvectors, statespace_flutter_eigenvectors, FlutterEigenvector,
};
use crate::stability::pk::{name_by_continuation, pk_sweep_with, PkForm};
use crate::stability::sweep::{statespace_sweep, EigenSweep};
use crate::stability::{DivergencePoint, FlutterPoint, ModeTable};
use crate::system::AeroelasticSystem;

/// What one method produced over a sweep.
#[derive(Debug, Clone)]
pub struct MethodOutcome {
    pub flutter: Vec<FlutterPoint>,
    pub divergence: Vec<DivergencePoint>,
    /// Every mode at every speed (`None` for the determinant, which has no speed sweep).
    pub table: Option<ModeTable>,
    /// Facts for the report (not warnings).
    pub notes: Vec<String>,
    /// The method's warnings.
    pub warnings: Vec<String>,
    /// The eigenvector of every oscillatory crossing (largest component 1.0).
    pub eigenvectors: Vec<FlutterEigenvector>,
    pub detail: Detail,
}

/// What only one method has.
#[derive(Debug, Clone)]
pub enum Detail {
    Pk,
    Determinant {
        /// The reduced-frequency range searched.
        settings: DeterminantSettings,
        /// Each point's branch name in k (the determinant follows its branches in k; the
        /// points are named as followed in speed).
        k_branches: Vec<String>,
        /// The flutter points a range given by the caller leaves out ([`outside_k_range`]):
        /// the caller words the warning.
        excluded: Vec<ExcludedPoint>,
    },
    StateSpace(Box<StateSpaceDetail>),
}

/// A flutter point the determinant finds over a wider reduced-frequency range (`searched`, the
/// default range joined with the one asked for) but not inside the one asked for (`k_range`).
#[derive(Debug, Clone, PartialEq)]
pub struct ExcludedPoint {
    /// The range asked for, (k_min, k_max).
    pub k_range: (f64, f64),
    /// The range the point was found over, (k_min, k_max).
    pub searched: (f64, f64),
    pub point: FlutterPoint,
}

/// The state space's fit, sweep and checks.
#[derive(Debug, Clone)]
pub struct StateSpaceDetail {
    /// The fit verified and refined over the speeds swept, and its trust record.
    pub fitted: LinearModel,
    pub sweep: EigenSweep,
    /// The sweep against p-k at its crossings and lightly damped modes.
    pub pk_check: Vec<PkComparison>,
    pub closed_loop: Option<ClosedLoop>,
}

/// The static divergence speeds of `system` (every method reports them but the state space,
/// whose sweep finds its own).
pub fn static_divergence(system: &AeroelasticSystem) -> Result<Vec<DivergencePoint>, FlutterError> {
    divergence_speeds(system).during("static divergence")
}

/// p-k over `speeds` with the equation `form`; `divergence` is the static divergence.
pub fn pk_outcome(
    system: &AeroelasticSystem,
    speeds: &[f64],
    form: PkForm,
    divergence: Vec<DivergencePoint>,
) -> Result<MethodOutcome, FlutterError> {
    let result = pk_sweep_with(system, speeds, form).during("p-k sweep")?;
    Ok(MethodOutcome {
        eigenvectors: flutter_eigenvectors(system, &result.flutter)
            .during("flutter eigenvectors")?,
        flutter: result.flutter.clone(),
        divergence,
        table: Some(ModeTable::from(&result)),
        notes: Vec::new(),
        warnings: result.warnings.clone(),
        detail: Detail::Pk,
    })
}

/// Two flutter points closer than this (relative in speed) are one: the determinant refines
/// its crossings to `CROSSING_RTOL` (1e-10), so one point found over two k ranges differs by
/// ~1e-10; 1e-6 is far below the spacing of distinct crossings.
const SAME_POINT_RTOL: f64 = 1e-6;

/// The flutter determinant's points over `settings`' k range within `sweep` = (start, stop),
/// named by p-k continuation; `k_range_given`: the range is the user's, and the points it
/// excludes (found over the default range joined with it) are warned about.
pub fn determinant_outcome(
    system: &AeroelasticSystem,
    settings: &DeterminantSettings,
    k_range_given: bool,
    sweep: (f64, f64),
    divergence: Vec<DivergencePoint>,
) -> Result<MethodOutcome, FlutterError> {
    let all = determinant_flutter(system, settings).during("flutter determinant")?;
    let excluded = if k_range_given {
        outside_k_range(system, settings, &all).during("flutter determinant")?
    } else {
        Vec::new()
    };
    let in_range: Vec<FlutterPoint> = all
        .into_iter()
        .filter(|p| p.speed >= sweep.0 && p.speed <= sweep.1)
        .collect();
    // Named as p-k and the state space name them (the mode followed in speed from wind-off);
    // the determinant's own branch names (followed in k) are kept apart.
    let flutter = name_by_continuation(system, &in_range)
        .during("naming the flutter points by p-k continuation")?;
    let k_branches: Vec<String> = in_range.iter().map(|p| p.mode.clone()).collect();
    let mut notes = Vec::new();
    if let Some((p, q)) = in_range
        .iter()
        .zip(&flutter)
        .find(|(p, q)| p.mode != q.mode)
    {
        notes.push(format!(
            "the point at U = {:.4} is on the k-branch that starts at the {} wind-off frequency \
             (the determinant follows its branches in k, from k = {} down); followed in speed \
             from wind-off, as p-k and the state space do, it is the {} mode",
            p.speed, p.mode, settings.k_max, q.mode
        ));
    }
    Ok(MethodOutcome {
        eigenvectors: flutter_eigenvectors(system, &flutter).during("flutter eigenvectors")?,
        flutter,
        divergence,
        table: None,
        notes,
        warnings: Vec::new(),
        detail: Detail::Determinant {
            settings: *settings,
            k_branches,
            excluded,
        },
    })
}

/// Flutter points the determinant finds over the default reduced-frequency range joined with
/// `settings`' but not inside `settings`' (and not among `found`): the range excludes them.
/// Nothing when `settings` covers the default range.
pub fn outside_k_range(
    system: &AeroelasticSystem,
    settings: &DeterminantSettings,
    found: &[FlutterPoint],
) -> Result<Vec<ExcludedPoint>, FlutterError> {
    let default = DeterminantSettings::default();
    if settings.k_min <= default.k_min && settings.k_max >= default.k_max {
        return Ok(Vec::new());
    }
    let wide = DeterminantSettings {
        k_min: settings.k_min.min(default.k_min),
        k_max: settings.k_max.max(default.k_max),
        ..default
    };
    Ok(determinant_flutter(system, &wide)?
        .into_iter()
        .filter(|p| !(settings.k_min..=settings.k_max).contains(&p.reduced_frequency))
        .filter(|p| {
            !found
                .iter()
                .any(|q| (q.speed - p.speed).abs() <= SAME_POINT_RTOL * p.speed)
        })
        .map(|point| ExcludedPoint {
            k_range: (settings.k_min, settings.k_max),
            searched: (wide.k_min, wide.k_max),
            point,
        })
        .collect())
}

/// The RFA fit of `spec` verified (and refined) over `speeds`, the state-space sweep, its check
/// against p-k and, with `closed`, the closed loop. `progress(i, n)` is called at each speed.
pub fn statespace_outcome(
    system: &AeroelasticSystem,
    spec: RfaSpec,
    speeds: &[f64],
    closed: Option<&ClosedLoopSettings>,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<MethodOutcome, FlutterError> {
    // Verified (and refined) over the speeds swept here, not the file's own sweep: a
    // `--speeds` range past the file's is where the user looks for flutter.
    let fitted = Case::new(system, spec, speeds.to_vec())?
        .fit(false)
        .during("the linear model")?;
    let realization = &fitted.fit.realization;
    let result =
        statespace_sweep(system, realization, speeds, progress).during("state-space sweep")?;
    let pk_check = statespace_against_pk(system, realization, &result)
        .during("checking the state space against p-k")?;
    let mut warnings: Vec<String> = fitted
        .fit
        .report
        .warnings
        .iter()
        .map(ToString::to_string)
        .chain(fitted.trust.warnings.iter().cloned())
        .chain(result.warnings.iter().cloned())
        .collect();
    warnings.extend(crate::stability::check::warnings(&pk_check));
    if !result.ambiguous.is_empty() {
        warnings.push(format!(
            "mode tracking stayed ambiguous at {} speed(s), first at U = {}",
            result.ambiguous.len(),
            result.ambiguous[0]
        ));
    }
    let closed_loop = match closed {
        Some(settings) => {
            Some(closed_loop(system, &fitted, settings, speeds).during("closed loop")?)
        }
        None => None,
    };
    let eigenvectors = statespace_flutter_eigenvectors(system, realization, &result.flutter)
        .during("flutter eigenvectors")?;
    Ok(MethodOutcome {
        eigenvectors,
        flutter: result.flutter.clone(),
        divergence: result.divergence.clone(),
        table: Some(ModeTable::from(&result)),
        notes: Vec::new(),
        warnings,
        detail: Detail::StateSpace(Box::new(StateSpaceDetail {
            fitted,
            sweep: result,
            pk_check,
            closed_loop,
        })),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Determinant and p-k solve the same condition (a root p = iω with k = ωb/U), each refined
    /// to 1e-12 or better: the bound of tests/flutter_references.rs (measured there at most
    /// 3.7e-13 over the shipped models).
    const ROUTES_RTOL: f64 = 4e-12;

    fn hodges_pierce() -> crate::Model {
        crate::Model::from_path(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/models/hodges_pierce.json"
        ))
        .unwrap()
    }

    /// Two routes to one flutter point: the determinant's outcome (named by continuation) and
    /// p-k's give the same speed and mode (Hodges & Pierce's section, U ≈ 2.18 bω_θ).
    #[test]
    fn determinant_and_pk_outcomes_agree() {
        let model = hodges_pierce();
        let system = model.system();
        let sweep = model.sweep();
        let det = determinant_outcome(
            system,
            &DeterminantSettings::default(),
            false,
            (sweep.start(), sweep.stop()),
            Vec::new(),
        )
        .unwrap();
        let pk = pk_outcome(system, &sweep.speeds(), PkForm::Complex, Vec::new()).unwrap();
        assert_eq!((det.flutter.len(), pk.flutter.len()), (1, 1));
        let (d, p) = (&det.flutter[0], &pk.flutter[0]);
        assert!((d.speed / p.speed - 1.0).abs() < ROUTES_RTOL, "{d:?} {p:?}");
        assert_eq!(d.mode, p.mode);
        assert!(det.warnings.is_empty() && det.table.is_none());
        assert_eq!(det.eigenvectors.len(), 1);
    }

    /// A k range that leaves the flutter point out finds none and says which point it left
    /// out; a range covering the default one says nothing (its boundary: equal to it).
    #[test]
    fn a_k_range_that_excludes_the_point_warns() {
        let model = hodges_pierce();
        let system = model.system();
        let narrow = DeterminantSettings {
            k_min: 1.0,
            k_max: 10.0,
            ..DeterminantSettings::default()
        };
        let o = determinant_outcome(system, &narrow, true, (0.05, 3.0), Vec::new()).unwrap();
        assert!(o.flutter.is_empty() && o.warnings.is_empty());
        let Detail::Determinant { excluded, .. } = &o.detail else {
            panic!("not the determinant's detail: {:?}", o.detail);
        };
        assert_eq!(excluded.len(), 1);
        let e = &excluded[0];
        let all = DeterminantSettings::default();
        // Copied from the settings: the same bits.
        let bits = |r: (f64, f64)| (r.0.to_bits(), r.1.to_bits());
        assert_eq!(bits(e.k_range), bits((1.0, 10.0)));
        assert_eq!(bits(e.searched), bits((all.k_min, all.k_max)));
        // The point the default range finds (one flutter point, U ≈ 2.18 bω_θ).
        let found = determinant_flutter(system, &all).unwrap();
        assert_eq!(found.len(), 1);
        assert!((e.point.speed - found[0].speed).abs() <= SAME_POINT_RTOL * found[0].speed);
        assert!(e.point.reduced_frequency < 1.0, "{e:?}");
        assert!(outside_k_range(system, &all, &[]).unwrap().is_empty());
    }
}
