//! The memetic island (`skyisles_evolve::memetic`) through the crate's public API: its
//! climbed plans enter and its best never worsens, its course does not depend on how
//! long the searches take, a snapshot taken during a search resumes exactly, without a
//! local search it is its base, and a broken search does not stop it.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use skyisles_evolve::{
    Algorithm, AlgorithmConfig, AlgorithmName, Evaluation, Individual, Island, IslandConfig, LocalSearch,
    MemeticConfig, MemeticPopulation, Problem, Replacement, SearchStart, SearchState,
};

/// Σ (x − 0.3)² over six genes, with an optional local search.
#[derive(Debug)]
struct Bowl(Option<Arc<dyn LocalSearch>>);

impl Problem for Bowl {
    fn dimension(&self) -> usize {
        6
    }
    fn evaluate(&self, genome: &[f64]) -> Evaluation {
        Evaluation::unconstrained(genome.iter().map(|x| (x - 0.3) * (x - 0.3)).sum())
    }
    fn local_search(&self) -> Option<Arc<dyn LocalSearch>> {
        self.0.clone()
    }
}

/// Nine tenths of the way to the bowl's bottom; `jitter` sleeps up to 3 ms first,
/// varying from call to call.
#[derive(Debug)]
struct MostOfTheWay {
    jitter: bool,
}

impl LocalSearch for MostOfTheWay {
    fn improve(&self, genome: &[f64], _cancel: &AtomicBool) -> Option<Vec<f64>> {
        if self.jitter {
            let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().subsec_nanos();
            std::thread::sleep(Duration::from_micros(u64::from(nanos % 3000)));
        }
        Some(genome.iter().map(|x| x + 0.9 * (0.3 - x)).collect())
    }
}

fn bowl(jitter: bool) -> Bowl {
    Bowl(Some(Arc::new(MostOfTheWay { jitter })))
}

fn memetic(every: u64) -> IslandConfig {
    let mut base = AlgorithmName::Ga.defaults();
    base.set_population(20);
    IslandConfig::with_algorithm(AlgorithmConfig::Memetic(MemeticConfig { base: Box::new(base), every }))
}

fn searches(island: &Island) -> SearchState {
    (island.population() as &dyn std::any::Any).downcast_ref::<MemeticPopulation>().unwrap().searches().clone()
}

#[test]
fn climbed_plans_enter_and_the_best_never_gets_worse_than_what_it_received() {
    let problem = bowl(false);
    let mut island = Island::new(&problem, memetic(5), 7, 1).unwrap();
    let mut no_immigrants = Island::new(&problem, memetic(5), 7, 1).unwrap();
    let mut ga_alone = {
        let mut base = AlgorithmName::Ga.defaults();
        base.set_population(20);
        Island::new(&problem, IslandConfig::with_algorithm(base), 7, 1).unwrap()
    };
    let mut best_received = f64::INFINITY;
    let mut best_so_far = island.best().evaluation.objective;
    for generation in 0..200u64 {
        if generation % 10 == 3 {
            // An immigrant near the bottom, better than anything the island holds.
            let genome = vec![0.3 + 1e-3 / (generation + 1) as f64; 6];
            let migrant = Individual::evaluated(&problem, genome);
            best_received = best_received.min(migrant.evaluation.objective);
            island.immigrate(&[migrant], &Replacement::Worst);
        }
        island.step(&problem);
        let best = island.best().evaluation.objective;
        assert!(best <= best_so_far, "generation {generation}: the best went from {best_so_far} to {best}");
        assert!(best <= best_received, "generation {generation}: {best} is worse than an immigrant's {best_received}");
        best_so_far = best;
        no_immigrants.step(&problem);
        ga_alone.step(&problem);
    }
    let state = searches(&island);
    assert!(state.searches >= 35 && state.improved > 0, "{state:?}");
    // Without immigrants the climbs alone still put the memetic island far ahead of
    // its base.
    let (climbed, alone) = (no_immigrants.best().evaluation.objective, ga_alone.best().evaluation.objective);
    assert!(climbed < alone * 1e-3, "memetic {climbed} against the GA's {alone}");
}

#[test]
fn the_course_does_not_depend_on_how_long_the_searches_take() {
    let (slow, quick) = (bowl(true), bowl(false));
    let mut a = Island::new(&slow, memetic(3), 11, 2).unwrap();
    let mut b = Island::new(&quick, memetic(3), 11, 2).unwrap();
    for _ in 0..90 {
        a.step(&slow);
        b.step(&quick);
    }
    assert!(searches(&a).searches >= 25, "{:?}", searches(&a));
    assert_eq!(a.snapshot(), b.snapshot());
}

#[test]
fn a_snapshot_taken_during_a_search_resumes_exactly() {
    let problem = bowl(true);
    let config = memetic(4);
    let mut a = Island::new(&problem, config.clone(), 5, 0).unwrap();
    for _ in 0..41 {
        a.step(&problem);
    }
    assert!(searches(&a).pending.is_some(), "a search is under way at the snapshot");
    let mut b = Island::resume(&config, a.snapshot()).unwrap();
    for _ in 0..40 {
        a.step(&problem);
        b.step(&problem);
    }
    assert_eq!(a.snapshot(), b.snapshot());
}

#[test]
fn without_a_local_search_it_is_its_base_algorithm() {
    let problem = Bowl(None);
    let mut base = AlgorithmName::Ga.defaults();
    base.set_population(20);
    let mut m = Island::new(&problem, memetic(3), 3, 0).unwrap();
    let mut ga = Island::new(&problem, IslandConfig::with_algorithm(base), 3, 0).unwrap();
    for _ in 0..50 {
        m.step(&problem);
        ga.step(&problem);
    }
    assert_eq!(m.best(), ga.best());
    assert_eq!(m.evaluations(), ga.evaluations());
    assert_eq!(searches(&m), SearchState::default());
}

#[derive(Debug)]
struct Panics;

impl LocalSearch for Panics {
    fn improve(&self, _genome: &[f64], _cancel: &AtomicBool) -> Option<Vec<f64>> {
        panic!("a broken local search")
    }
}

#[test]
fn a_search_that_panics_finds_nothing_and_the_island_goes_on() {
    let problem = Bowl(Some(Arc::new(Panics)));
    let mut island = Island::new(&problem, memetic(2), 1, 0).unwrap();
    for _ in 0..20 {
        island.step(&problem);
    }
    let state = searches(&island);
    assert_eq!((state.searches, state.improved), (9, 0), "{state:?}");
}

/// Two starts of its own: the bowl's bottom shifted by 0.01 and by 0.02 (better than
/// anything the GA finds in a few generations), the first `.0` of them quick; from a
/// plan, nothing.
#[derive(Debug)]
struct OwnStarts(usize);

impl LocalSearch for OwnStarts {
    fn improve(&self, _genome: &[f64], _cancel: &AtomicBool) -> Option<Vec<f64>> {
        None
    }
    fn own_starts(&self) -> usize {
        2
    }
    fn own_first(&self) -> usize {
        self.0
    }
    fn improve_own(&self, k: usize, _cancel: &AtomicBool) -> Option<Vec<f64>> {
        (k < 2).then(|| vec![0.31 + 0.01 * k as f64; 6])
    }
}

#[test]
fn the_local_methods_own_starts_are_climbed_first_and_their_plans_enter() {
    let problem = Bowl(Some(Arc::new(OwnStarts(0))));
    let config = memetic(5);
    let after = config.algorithm.own_starts_climbed_after();
    assert_eq!(after, Some(11), "two own searches, started after generations 1 and 6, the second collected after 11");
    let mut island = Island::new(&problem, config, 3, 0).unwrap();
    island.step(&problem);
    assert!(matches!(searches(&island).pending, Some((SearchStart::Own(0), 6))), "{:?}", searches(&island));
    for _ in 1..6 {
        island.step(&problem);
    }
    let state = searches(&island);
    assert_eq!((state.searches, state.improved), (1, 0), "no quick start: the first search is empty: {state:?}");
    assert!(matches!(state.pending, Some((SearchStart::Own(1), 11))), "then the others: {state:?}");
    for _ in 6..11 {
        island.step(&problem);
    }
    let state = searches(&island);
    assert_eq!((state.searches, state.improved), (2, 2), "both plans entered: {state:?}");
    assert!(matches!(state.pending, Some((SearchStart::Plan(_), 16))), "then plans: {state:?}");
    let own_bottom = problem.evaluate(&[0.31; 6]).objective;
    assert_eq!(island.best().evaluation.objective, own_bottom);
    let second = problem.evaluate(&[0.32; 6]).objective;
    let members: Vec<f64> =
        (0..island.population().len()).map(|i| island.population().member(i).evaluation.objective).collect();
    assert!(members.contains(&second), "start 1's plan is a member too: {members:?}");
    assert_eq!(AlgorithmName::Ga.defaults().own_starts_climbed_after(), None, "a GA climbs nothing");
}

#[test]
fn a_quick_own_start_enters_in_the_first_search_before_the_others() {
    let problem = Bowl(Some(Arc::new(OwnStarts(1))));
    let mut island = Island::new(&problem, memetic(5), 3, 0).unwrap();
    for _ in 0..6 {
        island.step(&problem);
    }
    let state = searches(&island);
    assert_eq!((state.searches, state.improved), (1, 1), "start 0's plan is in after generation 6: {state:?}");
    assert_eq!(island.best().evaluation.objective, problem.evaluate(&[0.31; 6]).objective);
    assert!(matches!(state.pending, Some((SearchStart::Own(1), 11))), "start 1 next: {state:?}");
    for _ in 6..11 {
        island.step(&problem);
    }
    assert_eq!(searches(&island).improved, 2, "start 1's plan entered too");
}

#[test]
fn bad_parameters_are_named() {
    let zero = MemeticConfig { every: 0, ..MemeticConfig::default() };
    assert_eq!(zero.validate().unwrap_err().field, "memetic.every");
    let huge = MemeticConfig { every: u64::MAX, ..MemeticConfig::default() };
    assert_eq!(huge.validate().unwrap_err().field, "memetic.every");
    let nested = MemeticConfig { base: Box::new(AlgorithmName::Memetic.defaults()), ..MemeticConfig::default() };
    assert_eq!(nested.validate().unwrap_err().field, "memetic.base");
    let mut bad_base = MemeticConfig::default();
    bad_base.base.set_population(0);
    assert!(bad_base.validate().unwrap_err().field.starts_with("ga."), "the base's own checks apply");
}

/// A climb that runs until it is cancelled (at most 30 s), then says whether it was.
#[derive(Debug, Default)]
struct UntilCancelled {
    saw_cancel: AtomicBool,
}

impl LocalSearch for UntilCancelled {
    fn improve(&self, genome: &[f64], cancel: &AtomicBool) -> Option<Vec<f64>> {
        let deadline = std::time::Instant::now() + Duration::from_secs(30);
        while std::time::Instant::now() < deadline {
            if cancel.load(Ordering::Relaxed) {
                self.saw_cancel.store(true, Ordering::Relaxed);
                return None;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Some(genome.to_vec())
    }
}

#[test]
fn an_island_waiting_for_its_climb_gives_up_when_its_loop_is_told_to_end() {
    let search = Arc::new(UntilCancelled::default());
    let problem = Bowl(Some(search.clone()));
    let mut island = Island::new(&problem, memetic(2), 5, 0).unwrap();
    island.step(&problem);
    island.step(&problem);
    assert!(matches!(searches(&island).pending, Some((SearchStart::Plan(_), 3))), "{:?}", searches(&island));
    // Generation 3 collects the climb: it would wait; the loop says it is ending.
    let asked = std::sync::atomic::AtomicU32::new(0);
    let interrupt = || asked.fetch_add(1, Ordering::Relaxed) >= 2;
    island.step_interruptible(&problem, Some(&interrupt));
    assert_eq!(island.generation(), 3, "the generation itself is complete");
    let state = searches(&island);
    assert_eq!(state.searches, 0, "nothing collected: {state:?}");
    assert!(matches!(state.pending, Some((SearchStart::Plan(_), 3))), "the climb stays pending: {state:?}");
    let told = (0..3000).any(|_| {
        std::thread::sleep(Duration::from_millis(10));
        search.saw_cancel.load(Ordering::Relaxed)
    });
    assert!(told, "the climb was told to give up");
}

/// Two starts of its own: start 0 climbs until cancelled (at most 30 s), start 1 gives
/// the bowl's bottom shifted by 0.01 at once.
#[derive(Debug, Default)]
struct OneSlowOneFast {
    slow: UntilCancelled,
}

impl LocalSearch for OneSlowOneFast {
    fn improve(&self, _genome: &[f64], _cancel: &AtomicBool) -> Option<Vec<f64>> {
        None
    }
    fn own_starts(&self) -> usize {
        2
    }
    fn own_first(&self) -> usize {
        2
    }
    fn improve_own(&self, k: usize, cancel: &AtomicBool) -> Option<Vec<f64>> {
        match k {
            0 => self.slow.improve(&[0.0; 6], cancel),
            _ => Some(vec![0.31; 6]),
        }
    }
}

#[test]
fn a_loop_that_ends_during_the_own_starts_keeps_the_climbs_that_were_done() {
    let search = Arc::new(OneSlowOneFast::default());
    let problem = Bowl(Some(search.clone()));
    let mut island = Island::new(&problem, memetic(2), 5, 0).unwrap();
    island.step(&problem);
    island.step(&problem);
    assert!(matches!(searches(&island).pending, Some((SearchStart::Own(0), 3))), "{:?}", searches(&island));
    // Start 1's plan is in long before the loop ends at generation 3's collection.
    std::thread::sleep(Duration::from_millis(100));
    let asked = std::sync::atomic::AtomicU32::new(0);
    let interrupt = || asked.fetch_add(1, Ordering::Relaxed) >= 2;
    island.step_interruptible(&problem, Some(&interrupt));
    assert_eq!(island.best().evaluation.objective, problem.evaluate(&[0.31; 6]).objective, "start 1's plan entered");
    let state = searches(&island);
    assert_eq!((state.searches, state.improved), (0, 1), "{state:?}");
    assert!(matches!(state.pending, Some((SearchStart::Own(0), 3))), "the search stays pending: {state:?}");
    let told = (0..3000).any(|_| {
        std::thread::sleep(Duration::from_millis(10));
        search.slow.saw_cancel.load(Ordering::Relaxed)
    });
    assert!(told, "the slow climb was told to give up");
}
