//! Which runs a shard flies: `--shard K/N` flies the runs `i ≡ K (mod N)`; `--shard auto` takes
//! K and N from the array variables of the engine it runs on.

/// A shard of a campaign.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based.
    pub index: u64,
    /// Shards in all.
    pub count: u64,
    /// Where K and N came from (`--shard`, or the engine and its variables).
    pub source: String,
}

impl Shard {
    /// The whole campaign.
    pub fn whole() -> Self {
        Shard {
            index: 0,
            count: 1,
            source: "unsharded".into(),
        }
    }

    /// Whether run `i` is this shard's.
    pub fn has(&self, i: u64) -> bool {
        i % self.count == self.index
    }

    /// `K/N` (0 ≤ K < N).
    pub fn parse(text: &str) -> Result<Self, String> {
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| format!("--shard {text}: expected K/N (e.g. 0/4) or auto"))?;
        let k: u64 = k
            .trim()
            .parse()
            .map_err(|_| format!("--shard {text}: K is not a number"))?;
        let n: u64 = n
            .trim()
            .parse()
            .map_err(|_| format!("--shard {text}: N is not a number"))?;
        if n == 0 || k >= n {
            return Err(format!("--shard {text}: needs 0 <= K < N"));
        }
        Ok(Shard {
            index: k,
            count: n,
            source: "--shard".into(),
        })
    }

    /// K and N from the environment (`get` reads a variable), in this order:
    /// - `T3_SHARD_INDEX` and `T3_SHARD_COUNT`, passed explicitly (a GitHub Actions matrix:
    ///   `${{ strategy.job-index }}` and `${{ strategy.job-total }}`);
    /// - GitLab's `parallel:`: `CI_NODE_INDEX` (from 1) and `CI_NODE_TOTAL`;
    /// - a Kubernetes Indexed Job: `JOB_COMPLETION_INDEX` and the completions count, which
    ///   Kubernetes does not set: pass it as `JOB_COMPLETIONS` (or `T3_SHARD_COUNT`);
    /// - a Slurm job array: `SLURM_ARRAY_TASK_ID` from `SLURM_ARRAY_TASK_MIN` (0 when unset)
    ///   and `SLURM_ARRAY_TASK_COUNT`, with a step of 1.
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Self, String> {
        let num = |name: &str| -> Result<Option<u64>, String> {
            match get(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse::<u64>()
                    .map(Some)
                    .map_err(|_| format!("--shard auto: {name}={v:?} is not a number")),
            }
        };
        let make = |k: u64, n: u64, source: &str| {
            if n == 0 || k >= n {
                Err(format!("--shard auto: {source} gives shard {k} of {n}"))
            } else {
                Ok(Shard {
                    index: k,
                    count: n,
                    source: source.into(),
                })
            }
        };
        if let (Some(k), Some(n)) = (num("T3_SHARD_INDEX")?, num("T3_SHARD_COUNT")?) {
            return make(k, n, "explicit (T3_SHARD_INDEX, T3_SHARD_COUNT)");
        }
        if let (Some(k), Some(n)) = (num("CI_NODE_INDEX")?, num("CI_NODE_TOTAL")?) {
            if k == 0 {
                return Err("--shard auto: CI_NODE_INDEX counts from 1, got 0".into());
            }
            return make(k - 1, n, "GitLab parallel (CI_NODE_INDEX, CI_NODE_TOTAL)");
        }
        if let Some(k) = num("JOB_COMPLETION_INDEX")? {
            let n = match num("JOB_COMPLETIONS")? {
                Some(n) => n,
                None => num("T3_SHARD_COUNT")?.ok_or(
                    "--shard auto: a Kubernetes Indexed Job (JOB_COMPLETION_INDEX) without \
                     its completions count: set JOB_COMPLETIONS in the pod's env",
                )?,
            };
            return make(
                k,
                n,
                "Kubernetes Indexed Job (JOB_COMPLETION_INDEX, JOB_COMPLETIONS)",
            );
        }
        if let (Some(id), Some(n)) = (num("SLURM_ARRAY_TASK_ID")?, num("SLURM_ARRAY_TASK_COUNT")?) {
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            if let Some(step) = num("SLURM_ARRAY_TASK_STEP")?
                && step != 1
            {
                return Err(format!(
                    "--shard auto: a Slurm array with step {step}: use --array=0-{} (step 1)",
                    n.saturating_sub(1)
                ));
            }
            let k = id.checked_sub(min).ok_or_else(|| {
                format!(
                    "--shard auto: SLURM_ARRAY_TASK_ID {id} is below SLURM_ARRAY_TASK_MIN {min}"
                )
            })?;
            return make(
                k,
                n,
                "Slurm job array (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT)",
            );
        }
        Err(
            "--shard auto: no shard variables found (looked for T3_SHARD_INDEX/T3_SHARD_COUNT, \
             CI_NODE_INDEX/CI_NODE_TOTAL, JOB_COMPLETION_INDEX/JOB_COMPLETIONS, \
             SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT)"
                .into(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            vars.iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn each_engine_gives_its_shard() {
        let s = Shard::from_env(env(&[("T3_SHARD_INDEX", "2"), ("T3_SHARD_COUNT", "5")])).unwrap();
        assert_eq!((s.index, s.count), (2, 5));
        let s = Shard::from_env(env(&[("CI_NODE_INDEX", "1"), ("CI_NODE_TOTAL", "3")])).unwrap();
        assert_eq!((s.index, s.count), (0, 3));
        assert!(s.source.contains("GitLab"));
        let s = Shard::from_env(env(&[
            ("JOB_COMPLETION_INDEX", "7"),
            ("JOB_COMPLETIONS", "8"),
        ]))
        .unwrap();
        assert_eq!((s.index, s.count), (7, 8));
        assert!(s.source.contains("Kubernetes"));
        let s = Shard::from_env(env(&[
            ("SLURM_ARRAY_TASK_ID", "4"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]))
        .unwrap();
        assert_eq!((s.index, s.count), (3, 4));
        assert!(s.source.contains("Slurm"));
        // The explicit pair wins over an engine's.
        let s = Shard::from_env(env(&[
            ("T3_SHARD_INDEX", "0"),
            ("T3_SHARD_COUNT", "2"),
            ("SLURM_ARRAY_TASK_ID", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ]))
        .unwrap();
        assert_eq!((s.index, s.count), (0, 2));
    }

    #[test]
    fn bad_or_missing_variables_are_errors_that_say_what() {
        let e = Shard::from_env(env(&[])).unwrap_err();
        assert!(
            e.contains("SLURM_ARRAY_TASK_ID") && e.contains("JOB_COMPLETION_INDEX"),
            "{e}"
        );
        let e = Shard::from_env(env(&[("JOB_COMPLETION_INDEX", "1")])).unwrap_err();
        assert!(e.contains("JOB_COMPLETIONS"), "{e}");
        let e =
            Shard::from_env(env(&[("CI_NODE_INDEX", "0"), ("CI_NODE_TOTAL", "2")])).unwrap_err();
        assert!(e.contains("from 1"), "{e}");
        let e =
            Shard::from_env(env(&[("T3_SHARD_INDEX", "3"), ("T3_SHARD_COUNT", "3")])).unwrap_err();
        assert!(e.contains("3 of 3"), "{e}");
        let e =
            Shard::from_env(env(&[("T3_SHARD_INDEX", "x"), ("T3_SHARD_COUNT", "3")])).unwrap_err();
        assert!(e.contains("not a number"), "{e}");
        for bad in ["3", "3/3", "a/2", "1/0", "-1/2"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(Shard::parse("1/3").unwrap().index, 1);
    }
}
