//! `--shard`: which part of the sequence this process writes, given on the command line or taken
//! from the scheduler that started it.
//!
//! - `I/N`: shard `I` (1-based) of `N`.
//! - `auto`: index and count from a Slurm job array. The array must be one evenly stepped
//!   range (`--array=1-8`, `0-7`, `5-12`, `0-15:4`, with or without a `%` limit); the task's
//!   position in it is the shard: `(SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN) /
//!   SLURM_ARRAY_TASK_STEP + 1` of `SLURM_ARRAY_TASK_COUNT`. A list that is not such a range
//!   (`--array=1,3,7`, which Slurm reports with step 1) is refused: positions in it would not
//!   say which frames the user meant.
//! - `auto/N`: the index from the scheduler, the count `N` from the command line: Kubernetes
//!   Indexed Jobs (`JOB_COMPLETION_INDEX`, 0-based, + 1; Kubernetes does not pass the Job's
//!   `completions` to the pod), or a Slurm array whose task count must then be `N` (so that a
//!   script that says `auto/8` refuses an array of another size, such as one task resubmitted
//!   alone).
//!
//! Resolution reads the environment through a function, so that tests inject one.

use std::fmt;

/// `--shard` as written on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardArg {
    /// `I/N`: shard `index` (1-based) of `count`.
    Given {
        /// 1-based index, at most `count`.
        index: usize,
        /// Number of shards, at least 1.
        count: usize,
    },
    /// `auto` (`count: None`) or `auto/N`: the index from the scheduler's variables.
    Auto {
        /// The count given as `auto/N`.
        count: Option<usize>,
    },
}

/// The Slurm array variables `auto` reads.
const SLURM_ID: &str = "SLURM_ARRAY_TASK_ID";
const SLURM_MIN: &str = "SLURM_ARRAY_TASK_MIN";
const SLURM_MAX: &str = "SLURM_ARRAY_TASK_MAX";
const SLURM_STEP: &str = "SLURM_ARRAY_TASK_STEP";
const SLURM_COUNT: &str = "SLURM_ARRAY_TASK_COUNT";
/// Set in every Slurm job, array or not.
const SLURM_JOB: &str = "SLURM_JOB_ID";
/// The 0-based index of a pod of a Kubernetes Indexed Job.
const K8S_INDEX: &str = "JOB_COMPLETION_INDEX";

/// Why `--shard auto` found no shard.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShardError(String);

impl fmt::Display for ShardError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "--shard: {}", self.0)
    }
}

impl std::error::Error for ShardError {}

/// Parses `I/N`, `auto` or `auto/N` (the `--shard` value parser).
pub fn parse(s: &str) -> Result<ShardArg, String> {
    let number = |t: &str| {
        t.trim()
            .parse::<usize>()
            .map_err(|_| format!("\"{t}\" is not a number"))
    };
    let (i, n) = s.split_once('/').map_or((s, None), |(i, n)| (i, Some(n)));
    let count = n.map(number).transpose()?;
    if count == Some(0) {
        return Err(format!("shard {s}: N must be at least 1"));
    }
    if i.trim() == "auto" {
        return Ok(ShardArg::Auto { count });
    }
    let Some(count) = count else {
        return Err("expected I/N (e.g. 2/8), auto or auto/N".into());
    };
    let index = number(i)?;
    if index == 0 || index > count {
        return Err(format!("shard {s}: I must be between 1 and {count}"));
    }
    Ok(ShardArg::Given { index, count })
}

impl ShardArg {
    /// [`ShardArg::resolve`] in this process's environment.
    pub fn resolve_here(self) -> Result<(usize, usize), ShardError> {
        self.resolve(&|name| std::env::var_os(name).map(|v| v.to_string_lossy().into_owned()))
    }

    /// The shard as `(index, count)`, 1-based, reading the scheduler's variables through `env`
    /// (`None` for unset; an empty value counts as unset).
    pub fn resolve(
        self,
        env: &dyn Fn(&str) -> Option<String>,
    ) -> Result<(usize, usize), ShardError> {
        let count = match self {
            ShardArg::Given { index, count } => return Ok((index, count)),
            ShardArg::Auto { count } => count,
        };
        let var = |name: &str| env(name).filter(|v| !v.is_empty());
        let slurm = var(SLURM_ID).is_some();
        let k8s = var(K8S_INDEX).is_some();
        match (slurm, k8s) {
            (true, true) => Err(ShardError(format!(
                "both {SLURM_ID} (a Slurm job array) and {K8S_INDEX} (a Kubernetes Indexed \
                 Job) are set: give the shard as I/N"
            ))),
            (true, false) => slurm_shard(&var, count),
            (false, true) => kubernetes_shard(&var, count),
            (false, false) => Err(ShardError(match var(SLURM_JOB) {
                Some(job) => format!(
                    "auto: Slurm job {job} is not an array job ({SLURM_ID} is unset): submit \
                     it with sbatch --array=1-N, or give the shard as I/N"
                ),
                None => format!(
                    "auto: no scheduler's task index in the environment: {SLURM_ID} (Slurm \
                     job arrays, sbatch --array) and {K8S_INDEX} (Kubernetes Indexed Jobs) are \
                     unset; give the shard as I/N"
                ),
            })),
        }
    }
}

/// A variable's value as a number; `Ok(None)` when unset.
fn number(var: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<Option<usize>, ShardError> {
    var(name)
        .map(|v| {
            v.trim().parse::<usize>().map_err(|_| {
                ShardError(format!("{name}=\"{v}\" is not a non-negative whole number"))
            })
        })
        .transpose()
}

fn required(var: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<usize, ShardError> {
    number(var, name)?.ok_or_else(|| {
        ShardError(format!(
            "auto: {SLURM_ID} is set but {name} is not: Slurm sets both in every task of a \
             job array; give the shard as I/N"
        ))
    })
}

/// The task's position in its Slurm array.
fn slurm_shard(
    var: &dyn Fn(&str) -> Option<String>,
    given: Option<usize>,
) -> Result<(usize, usize), ShardError> {
    let id = required(var, SLURM_ID)?;
    let min = required(var, SLURM_MIN)?;
    let count = required(var, SLURM_COUNT)?;
    let step = number(var, SLURM_STEP)?.unwrap_or(1);
    let max = number(var, SLURM_MAX)?;
    let describe = || {
        let max = max.map_or("unset".into(), |m| m.to_string());
        format!("{SLURM_ID}={id}, MIN={min}, MAX={max}, STEP={step}, COUNT={count}")
    };
    let last = (count.max(1) - 1)
        .checked_mul(step)
        .and_then(|d| d.checked_add(min));
    let even = count >= 1 && step >= 1 && max.is_none_or(|max| last == Some(max));
    if !even {
        return Err(ShardError(format!(
            "auto: the Slurm array is not one evenly stepped range ({}): submit it as \
             --array=1-N (or 0-(N-1), or A-B:S), or give the shard as I/N",
            describe()
        )));
    }
    if id < min || (id - min) % step != 0 || (id - min) / step >= count {
        return Err(ShardError(format!(
            "auto: task {id} is not in its Slurm array ({})",
            describe()
        )));
    }
    let index = (id - min) / step + 1;
    if let Some(n) = given
        && n != count
    {
        return Err(ShardError(format!(
            "auto/{n}: the Slurm array has {count} task{}, not {n} ({}): submit it with \
             {n} tasks (--array=1-{n}); to redo one shard, give it as I/{n}",
            if count == 1 { "" } else { "s" },
            describe()
        )));
    }
    Ok((index, count))
}

/// `JOB_COMPLETION_INDEX + 1` of the count given as `auto/N`.
fn kubernetes_shard(
    var: &dyn Fn(&str) -> Option<String>,
    given: Option<usize>,
) -> Result<(usize, usize), ShardError> {
    let index = number(var, K8S_INDEX)?.unwrap_or_default();
    let Some(count) = given else {
        return Err(ShardError(format!(
            "auto: {K8S_INDEX}={index} is set (a Kubernetes Indexed Job), but Kubernetes does \
             not pass the number of completions: give it as --shard auto/N, N = the Job's \
             spec.completions"
        )));
    };
    if index >= count {
        return Err(ShardError(format!(
            "auto/{count}: {K8S_INDEX}={index} is beyond {count} shards (indices 0 to {}): N \
             must be the Job's spec.completions",
            count - 1
        )));
    }
    Ok((index + 1, count))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Resolves `arg` in an environment holding exactly `vars`.
    fn resolve(arg: &str, vars: &[(&str, &str)]) -> Result<(usize, usize), String> {
        let env = |name: &str| {
            vars.iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| v.to_string())
        };
        parse(arg)?.resolve(&env).map_err(|e| e.to_string())
    }

    /// The variables Slurm 22.05 set in the task `id` of `sbatch --array=…` (as printed by
    /// `env` in a job of the test cluster): min, max, step, count.
    fn slurm(id: usize, min: usize, max: usize, step: usize, count: usize) -> Vec<[String; 2]> {
        [
            (SLURM_JOB, 100 + id),
            (SLURM_ID, id),
            (SLURM_MIN, min),
            (SLURM_MAX, max),
            (SLURM_STEP, step),
            (SLURM_COUNT, count),
        ]
        .iter()
        .map(|(k, v)| [k.to_string(), v.to_string()])
        .collect()
    }

    fn with(vars: &[[String; 2]], arg: &str) -> Result<(usize, usize), String> {
        let pairs: Vec<(&str, &str)> = vars.iter().map(|[k, v]| (&k[..], &v[..])).collect();
        resolve(arg, &pairs)
    }

    #[test]
    fn given_shards_parse_and_ignore_the_environment() {
        assert_eq!(resolve("2/8", &[]), Ok((2, 8)));
        assert_eq!(resolve(" 8 / 8 ", &[(SLURM_ID, "3")]), Ok((8, 8)));
        assert!(parse("0/8").unwrap_err().contains("between 1 and 8"));
        assert!(parse("9/8").unwrap_err().contains("between 1 and 8"));
        assert!(parse("1/0").unwrap_err().contains("at least 1"));
        assert!(parse("auto/0").unwrap_err().contains("at least 1"));
        assert!(parse("3").unwrap_err().contains("expected I/N"));
        assert!(parse("x/4").unwrap_err().contains("\"x\" is not a number"));
        assert!(
            parse("auto/x")
                .unwrap_err()
                .contains("\"x\" is not a number")
        );
        assert_eq!(parse("auto"), Ok(ShardArg::Auto { count: None }));
        assert_eq!(parse("auto/4"), Ok(ShardArg::Auto { count: Some(4) }));
    }

    #[test]
    fn slurm_arrays_give_the_position_of_the_task_in_any_range() {
        // --array=1-4 and --array=0-3: the same four shards.
        for id in 1..=4 {
            assert_eq!(with(&slurm(id, 1, 4, 1, 4), "auto"), Ok((id, 4)));
            assert_eq!(with(&slurm(id - 1, 0, 3, 1, 4), "auto"), Ok((id, 4)));
        }
        // --array=5-12 and a concurrency limit (--array=0-7%2 reports the same variables).
        assert_eq!(with(&slurm(5, 5, 12, 1, 8), "auto"), Ok((1, 8)));
        assert_eq!(with(&slurm(12, 5, 12, 1, 8), "auto"), Ok((8, 8)));
        // --array=0-15:4 runs tasks 0, 4, 8 and 12 (MAX = 12): shards 1 to 4 of 4.
        for (k, id) in [0, 4, 8, 12].into_iter().enumerate() {
            assert_eq!(with(&slurm(id, 0, 12, 4, 4), "auto"), Ok((k + 1, 4)));
        }
        // A one-task array is one shard of one.
        assert_eq!(with(&slurm(3, 3, 3, 1, 1), "auto"), Ok((1, 1)));
        // Without MAX and STEP (not Slurm's own, but a wrapper's), ID − MIN + 1 of COUNT.
        let minimal = [(SLURM_ID, "7"), (SLURM_MIN, "0"), (SLURM_COUNT, "8")];
        assert_eq!(resolve("auto", &minimal), Ok((8, 8)));
    }

    #[test]
    fn slurm_lists_that_are_not_one_range_are_refused() {
        // --array=1,3,7: Slurm reports MIN 1, MAX 7, STEP 1, COUNT 3.
        let e = with(&slurm(3, 1, 7, 1, 3), "auto").unwrap_err();
        assert_eq!(
            e,
            "--shard: auto: the Slurm array is not one evenly stepped range \
             (SLURM_ARRAY_TASK_ID=3, MIN=1, MAX=7, STEP=1, COUNT=3): submit it as \
             --array=1-N (or 0-(N-1), or A-B:S), or give the shard as I/N"
        );
        // --array=1-7:2,20: MIN 1, MAX 20, STEP 2, COUNT 5.
        assert!(with(&slurm(20, 1, 20, 2, 5), "auto").is_err());
        // A task outside its array, and a step of 0.
        assert!(
            with(&slurm(5, 0, 12, 4, 4), "auto")
                .unwrap_err()
                .contains("not in")
        );
        assert!(
            with(&slurm(0, 0, 0, 0, 1), "auto")
                .unwrap_err()
                .contains("evenly")
        );
    }

    #[test]
    fn auto_with_a_count_checks_the_slurm_array_size() {
        assert_eq!(with(&slurm(2, 1, 4, 1, 4), "auto/4"), Ok((2, 4)));
        // One task of a four-shard script resubmitted alone (--array=3).
        assert_eq!(
            with(&slurm(3, 3, 3, 1, 1), "auto/4").unwrap_err(),
            "--shard: auto/4: the Slurm array has 1 task, not 4 (SLURM_ARRAY_TASK_ID=3, \
             MIN=3, MAX=3, STEP=1, COUNT=1): submit it with 4 tasks (--array=1-4); to redo one \
             shard, give it as I/4"
        );
    }

    #[test]
    fn kubernetes_indexed_jobs_need_the_count() {
        assert_eq!(resolve("auto/8", &[(K8S_INDEX, "0")]), Ok((1, 8)));
        assert_eq!(resolve("auto/8", &[(K8S_INDEX, "7")]), Ok((8, 8)));
        assert_eq!(
            resolve("auto", &[(K8S_INDEX, "3")]).unwrap_err(),
            "--shard: auto: JOB_COMPLETION_INDEX=3 is set (a Kubernetes Indexed Job), but \
             Kubernetes does not pass the number of completions: give it as --shard auto/N, N = \
             the Job's spec.completions"
        );
        assert_eq!(
            resolve("auto/8", &[(K8S_INDEX, "8")]).unwrap_err(),
            "--shard: auto/8: JOB_COMPLETION_INDEX=8 is beyond 8 shards (indices 0 to 7): N \
             must be the Job's spec.completions"
        );
    }

    #[test]
    fn a_missing_or_broken_environment_names_the_variables() {
        assert_eq!(
            resolve("auto", &[]).unwrap_err(),
            "--shard: auto: no scheduler's task index in the environment: SLURM_ARRAY_TASK_ID \
             (Slurm job arrays, sbatch --array) and JOB_COMPLETION_INDEX (Kubernetes Indexed \
             Jobs) are unset; give the shard as I/N"
        );
        // Empty values are unset values.
        assert!(resolve("auto", &[(SLURM_ID, ""), (K8S_INDEX, "")]).is_err());
        assert_eq!(
            resolve("auto", &[(SLURM_JOB, "42")]).unwrap_err(),
            "--shard: auto: Slurm job 42 is not an array job (SLURM_ARRAY_TASK_ID is unset): \
             submit it with sbatch --array=1-N, or give the shard as I/N"
        );
        assert_eq!(
            resolve("auto", &[(SLURM_ID, "2"), (SLURM_MIN, "1")]).unwrap_err(),
            "--shard: auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: \
             Slurm sets both in every task of a job array; give the shard as I/N"
        );
        assert_eq!(
            resolve(
                "auto",
                &[(SLURM_ID, "two"), (SLURM_MIN, "1"), (SLURM_COUNT, "4")]
            )
            .unwrap_err(),
            "--shard: SLURM_ARRAY_TASK_ID=\"two\" is not a non-negative whole number"
        );
        assert!(
            resolve("auto/4", &[(K8S_INDEX, "-1")])
                .unwrap_err()
                .contains("JOB_COMPLETION_INDEX=\"-1\"")
        );
        assert!(
            resolve("auto/4", &[(K8S_INDEX, "1"), (SLURM_ID, "1")])
                .unwrap_err()
                .contains("both")
        );
    }
}
