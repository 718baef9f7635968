//! Sharded studies: which part of a study one process of a job array computes.
//!
//! `--shard K/N` is one-based: shard `K` of `N`, `1 ≤ K ≤ N` ("shard 1 of 4", as
//! `cargo nextest --partition` and Playwright count). A Slurm job array gives
//! `SLURM_ARRAY_TASK_ID` (the task's index, from whatever `--array=` range was asked for),
//! `SLURM_ARRAY_TASK_MIN` and `SLURM_ARRAY_TASK_COUNT`: the shard is
//! `ID − MIN + 1` of `COUNT`, so `--array=0-3` and `--array=1-4` both give shards 1..=4.
//! When both the flag and the variables are there they must name the same shard; a
//! conflict is refused (it is a job script that says two things), never resolved
//! silently.
//!
//! The units of work are split into `N` contiguous runs of whole blocks (a block: the
//! [`LANES`](crate::model::rail::LANES) speeds one lane kernel advances together), so
//! every lane kernel of a shard sees the lanes the unsharded run gives it.

use std::ops::Range;

/// One shard of a study: `index` of `count`, one-based.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// This shard, `1..=count`.
    pub index: usize,
    /// Shards in the study.
    pub count: usize,
}

/// The most shards a study is split into (a job array larger than this is a typo).
pub const MAX_SHARDS: usize = 100_000;

/// A `--shard` value or the Slurm variables that cannot be used, and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShardError {
    /// `--shard` is not `K/N` with `1 ≤ K ≤ N`.
    #[error("--shard {given}: {problem}")]
    Flag {
        /// The value given.
        given: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A Slurm variable is missing, not a number, or inconsistent.
    #[error("{variable}={value}: {problem}")]
    Env {
        /// The variable.
        variable: &'static str,
        /// Its value (empty when unset).
        value: String,
        /// What is wrong.
        problem: String,
    },
    /// The flag and the Slurm array name different shards.
    #[error(
        "--shard {flag} and the Slurm array's task (SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN + 1 \
         = {env} of SLURM_ARRAY_TASK_COUNT) name different shards: give one of them \
         (or the same shard in both)"
    )]
    Conflict {
        /// The shard of `--shard`.
        flag: Shard,
        /// The shard of the environment.
        env: Shard,
    },
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Parse `K/N` (one-based `K`).
    pub fn parse(s: &str) -> Result<Shard, ShardError> {
        let err = |problem: &str| ShardError::Flag {
            given: s.to_string(),
            problem: problem.to_string(),
        };
        let (k, n) = s
            .trim()
            .split_once('/')
            .ok_or_else(|| err("expected K/N, e.g. 1/4 (shard 1 of 4)"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| err("K is not a whole number (expected K/N, e.g. 1/4)"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| err("N is not a whole number (expected K/N, e.g. 1/4)"))?;
        Shard::new(k, n).map_err(|p| err(&p))
    }

    /// Shard `index` of `count`, checked.
    pub fn new(index: usize, count: usize) -> Result<Shard, String> {
        if count == 0 || count > MAX_SHARDS {
            return Err(format!("N must be within 1..={MAX_SHARDS}"));
        }
        if index == 0 {
            return Err("K counts from 1 (shard 1 is the first)".into());
        }
        if index > count {
            return Err(format!("K must be within 1..={count}"));
        }
        Ok(Shard { index, count })
    }

    /// The shard of a Slurm job array, from `var` (the process environment in use:
    /// `|k| std::env::var(k).ok()`); `None` outside an array job (no `SLURM_ARRAY_TASK_ID`).
    pub fn from_slurm(var: impl Fn(&str) -> Option<String>) -> Result<Option<Shard>, ShardError> {
        const ID: &str = "SLURM_ARRAY_TASK_ID";
        const MIN: &str = "SLURM_ARRAY_TASK_MIN";
        const MAX: &str = "SLURM_ARRAY_TASK_MAX";
        const COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
        const STEP: &str = "SLURM_ARRAY_TASK_STEP";
        let Some(id) = var(ID) else {
            return Ok(None);
        };
        let number = |variable: &'static str, value: Option<String>| {
            let value = value.unwrap_or_default();
            value.trim().parse::<usize>().map_err(|_| ShardError::Env {
                variable,
                problem: if value.is_empty() {
                    format!("not set, but {ID} is: a job array sets both")
                } else {
                    "not a whole number".into()
                },
                value,
            })
        };
        let id_n = number(ID, Some(id.clone()))?;
        let count = number(COUNT, var(COUNT))?;
        let min = number(MIN, var(MIN))?;
        if let Some(step) = var(STEP)
            && step.trim() != "1"
        {
            return Err(ShardError::Env {
                variable: STEP,
                value: step,
                problem: "the array must be a contiguous range (--array=A-B, step 1)".into(),
            });
        }
        if let Some(max) = var(MAX) {
            let max_n = number(MAX, Some(max.clone()))?;
            if max_n < min || max_n - min + 1 != count {
                return Err(ShardError::Env {
                    variable: MAX,
                    value: max,
                    problem: format!(
                        "the array is not contiguous: {MIN}={min} to {MAX}={max_n} is not \
                         {COUNT}={count} tasks (use --array=A-B without gaps or a step)"
                    ),
                });
            }
        }
        if id_n < min {
            return Err(ShardError::Env {
                variable: ID,
                value: id,
                problem: format!("below {MIN}={min}"),
            });
        }
        Shard::new(id_n - min + 1, count)
            .map(Some)
            .map_err(|problem| ShardError::Env {
                variable: ID,
                value: id,
                problem: format!("shard {} of {count}: {problem}", id_n - min + 1),
            })
    }

    /// The shard to run: the flag's, the Slurm array's, or none; both must agree.
    pub fn resolve(
        flag: Option<Shard>,
        var: impl Fn(&str) -> Option<String>,
    ) -> Result<Option<Shard>, ShardError> {
        let env = Shard::from_slurm(var)?;
        match (flag, env) {
            (Some(f), Some(e)) if f != e => Err(ShardError::Conflict { flag: f, env: e }),
            (Some(f), _) => Ok(Some(f)),
            (None, e) => Ok(e),
        }
    }

    /// This shard's part of `0..units`: the `count` parts are contiguous, in order, and
    /// differ in length by at most one, the longer first (with fewer units than shards,
    /// the last shards are empty).
    pub fn range(self, units: usize) -> Range<usize> {
        let at = |k: usize| (k * units).div_ceil(self.count);
        at(self.index - 1)..at(self.index)
    }

    /// As [`range`](Shard::range) over whole blocks of `block` units (the last block may be
    /// short): the range of units.
    pub fn block_range(self, units: usize, block: usize) -> Range<usize> {
        let blocks = units.div_ceil(block);
        let b = self.range(blocks);
        (b.start * block).min(units)..(b.end * block).min(units)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_cover_the_units_once_in_order() {
        for units in [0, 1, 7, 8, 9, 61, 100] {
            for count in 1..=12 {
                let mut next = 0;
                for index in 1..=count {
                    let r = Shard { index, count }.block_range(units, 8);
                    assert_eq!(r.start, next, "{units} {count} {index}");
                    assert!(r.start.is_multiple_of(8) || r.is_empty());
                    next = r.end;
                }
                assert_eq!(next, units);
                let first = Shard { index: 1, count }.range(units).len();
                let last = Shard {
                    index: count,
                    count,
                }
                .range(units)
                .len();
                assert!(first >= last && first - last <= 1, "{units} {count}");
            }
        }
    }

    #[test]
    fn flags_are_checked() {
        assert_eq!(Shard::parse("2/4"), Ok(Shard { index: 2, count: 4 }));
        for bad in ["0/4", "5/4", "1/0", "x/4", "1", "1/4/2", "-1/4"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
    }

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |k| {
            vars.iter()
                .find(|(n, _)| *n == k)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn slurm_arrays_from_zero_or_one_give_shards_from_one() {
        let zero = [
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
            ("SLURM_ARRAY_TASK_MAX", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(
            Shard::from_slurm(env(&zero)),
            Ok(Some(Shard { index: 1, count: 4 }))
        );
        let one = [
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert_eq!(
            Shard::from_slurm(env(&one)),
            Ok(Some(Shard { index: 4, count: 4 }))
        );
        assert_eq!(Shard::from_slurm(env(&[])), Ok(None));
        let flag = Some(Shard { index: 2, count: 4 });
        assert!(matches!(
            Shard::resolve(flag, env(&one)),
            Err(ShardError::Conflict { .. })
        ));
        assert_eq!(Shard::resolve(flag, env(&[])), Ok(flag));
        let past = [
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ];
        assert!(Shard::from_slurm(env(&past)).is_err());
    }
}
