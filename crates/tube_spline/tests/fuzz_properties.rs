//! The fuzz targets on the stable toolchain, bounded: the committed corpus
//! of `fuzz/corpus/` (every crash `cargo fuzz` found stays there as a
//! regression), then seeded random and mutated inputs. The same bodies as
//! `fuzz/fuzz_targets/` (`tube_spline::testing::fuzz`), so a promise the
//! fuzzer checks is checked here on every CI run.

use std::path::Path;
use tube_spline::testing::SplitMix64;
use tube_spline::testing::fuzz;

/// The files of one target's corpus (empty where there is none).
fn corpus(target: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fuzz/corpus")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    files.sort();
    files.iter().filter_map(|p| std::fs::read(p).ok()).collect()
}

fn random_bytes(rng: &mut SplitMix64, len: usize) -> Vec<u8> {
    (0..len).map(|_| rng.next_u64() as u8).collect()
}

#[test]
fn the_builder_target_holds_on_its_corpus_and_random_inputs() {
    let corpus = corpus("builder");
    for input in &corpus {
        fuzz::builder(input);
    }
    let mut rng = SplitMix64::new(25_2026);
    let (mut built, mut ok, mut err) = (0, 0, 0);
    let cases = 6000;
    for _ in 0..cases {
        let len = 16 + (rng.next_u64() % 240) as usize;
        let r = fuzz::builder(&random_bytes(&mut rng, len));
        built += usize::from(r.built);
        (ok, err) = (ok + r.ok, err + r.err);
    }
    println!("{built} of {cases} random inputs built a model; {ok} calls Ok, {err} Err");
    // Not vacuous: models get built and both outcomes are exercised.
    assert!(
        built * 20 > cases && ok * 3 > cases && err * 12 > cases,
        "{built} {ok} {err}"
    );
    // Mutations of the corpus: a few bytes changed each.
    for input in corpus.iter().filter(|c| !c.is_empty()) {
        for _ in 0..4 {
            let mut m = input.clone();
            for _ in 0..3 {
                let i = (rng.next_u64() as usize) % m.len();
                m[i] = rng.next_u64() as u8;
            }
            fuzz::builder(&m);
        }
    }
}

#[test]
fn the_parse_file_target_holds_on_its_corpus_and_mutated_assets() {
    for input in corpus("parse_file") {
        fuzz::parse_file(&input);
    }
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let mut texts: Vec<Vec<u8>> = std::fs::read_dir(assets)
        .expect("assets")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().ends_with(".tube.ron"))
        .filter_map(|p| std::fs::read(p).ok())
        .collect();
    texts.sort();
    let mut rng = SplitMix64::new(25_2027);
    // Numbers replaced by edge values, keys and brackets dropped, bytes flipped.
    let edges: [&[u8]; 8] = [
        b"1e308", b"-1e308", b"5e-324", b"0.0", b"-1.0", b"1e-300", b"NaN", b"inf",
    ];
    for text in &texts {
        for _ in 0..150 {
            let mut m = text.clone();
            match rng.next_u64() % 3 {
                0 => {
                    let digits: Vec<usize> =
                        (0..m.len()).filter(|&i| m[i].is_ascii_digit()).collect();
                    let i = digits[(rng.next_u64() as usize) % digits.len()];
                    let end = (i..m.len())
                        .find(|&j| {
                            !(m[j].is_ascii_digit() || m[j] == b'.' || m[j] == b'e' || m[j] == b'-')
                        })
                        .unwrap_or(m.len());
                    let e = edges[(rng.next_u64() as usize) % edges.len()];
                    m.splice(i..end, e.iter().copied());
                }
                1 => {
                    let i = (rng.next_u64() as usize) % m.len();
                    let len = 1 + (rng.next_u64() as usize) % 8;
                    m.drain(i..(i + len).min(m.len()));
                }
                _ => {
                    let i = (rng.next_u64() as usize) % m.len();
                    m[i] = rng.next_u64() as u8;
                }
            }
            fuzz::parse_file(&m);
        }
    }
}
