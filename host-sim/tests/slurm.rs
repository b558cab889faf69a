//! `hess study` on a real Slurm: a single-node cluster started by hand
//! (`scripts/slurm/local-cluster.sh`, Debian's slurmctld, slurmd, munge), the smoke study
//! submitted as a job array with its merge job (`scripts/slurm/submit-study.sh`), the merged
//! report compared byte for byte with an unsharded run, and a failing task that must fail the
//! array with its exit code and cancel the merge. Ignored by default; CI installs Slurm
//! (`.ci/run`) and runs it with `--include-ignored`. Without the Slurm binaries it fails.

mod common;
use common::repo;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn script(name: &str) -> PathBuf {
    repo().join("scripts/slurm").join(name)
}

fn text(o: &Output) -> String {
    format!(
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A free TCP port on the loopback interface (for this test's own slurmctld and slurmd).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The cluster of this test: stopped (only its own daemons, by PID) however the test ends.
struct Cluster {
    env: Vec<(String, String)>,
}

impl Cluster {
    fn cmd(&self, program: &Path) -> Command {
        let mut c = Command::new(program);
        c.envs(self.env.iter().map(|(k, v)| (k, v)))
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("SLURM_JOB_ID");
        c
    }

    fn start(dir: &Path) -> Cluster {
        let ctld = free_port();
        let slurmd = loop {
            let p = free_port();
            if p != ctld {
                break p;
            }
        };
        let env = vec![
            ("SLURM_LOCAL_DIR".to_string(), dir.display().to_string()),
            ("SLURM_LOCAL_CTLD_PORT".into(), ctld.to_string()),
            ("SLURM_LOCAL_SLURMD_PORT".into(), slurmd.to_string()),
            (
                "SLURM_CONF".into(),
                dir.join("etc/slurm.conf").display().to_string(),
            ),
            (
                "PATH".into(),
                format!(
                    "{}:/usr/sbin:/sbin",
                    std::env::var("PATH").unwrap_or_default()
                ),
            ),
        ];
        let c = Cluster { env };
        let o = c
            .cmd(&script("local-cluster.sh"))
            .arg("start")
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "the cluster did not start: {}",
            text(&o)
        );
        c
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = self.cmd(&script("local-cluster.sh")).arg("stop").output();
    }
}

fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// JobState and ExitCode of each record of a job (array: one per task).
fn job_records(c: &Cluster, id: &str) -> Vec<(String, String)> {
    let o = c
        .cmd(Path::new("scontrol"))
        .args(["-o", "show", "job", id])
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| {
            let field = |k: &str| {
                l.split_whitespace()
                    .find_map(|w| w.strip_prefix(k))
                    .unwrap_or("")
                    .to_string()
            };
            (field("JobState="), field("ExitCode="))
        })
        .collect()
}

/// "array job 12 (…), merge job 13; …" → ("12", "13").
fn job_ids(o: &Output) -> (String, String) {
    let s = String::from_utf8_lossy(&o.stdout);
    let line = s
        .lines()
        .find(|l| l.starts_with("array job "))
        .unwrap_or_else(|| panic!("no job ids in {}", text(o)));
    let w: Vec<&str> = line.split_whitespace().collect();
    let merge = w
        .iter()
        .position(|x| *x == "merge")
        .map(|i| w[i + 2].trim_end_matches(';'))
        .unwrap();
    (w[2].to_string(), merge.to_string())
}

#[test]
#[ignore = "needs slurm: CI installs it (scripts/slurm/local-cluster.sh install)"]
fn a_study_runs_as_a_slurm_array_and_its_merge_equals_the_unsharded_run() {
    // No Slurm, no pass: this test is the proof that the array scripts work.
    let missing: Vec<&str> = [
        "munged",
        "mungekey",
        "slurmctld",
        "slurmd",
        "sbatch",
        "squeue",
        "scontrol",
        "sinfo",
    ]
    .into_iter()
    .filter(|b| {
        !Command::new("sh")
            .args(["-c", &format!("PATH=$PATH:/usr/sbin:/sbin command -v {b}")])
            .output()
            .is_ok_and(|o| o.status.success())
    })
    .collect();
    assert!(
        missing.is_empty(),
        "Slurm is not installed (missing {missing:?}): run `scripts/slurm/local-cluster.sh install` as root on Debian (CI's .ci/run does)"
    );
    let tmp = tempfile::tempdir().unwrap();
    let hess = PathBuf::from(env!("CARGO_BIN_EXE_hess"));
    let study = repo().join("studies/smoke.toml");

    // the reference: the whole study in one run
    let whole = tmp.path().join("whole");
    let o = Command::new(&hess)
        .args(["study", "run"])
        .arg(&study)
        .arg("--out")
        .arg(&whole)
        .arg("--quiet")
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));

    let cluster = Cluster::start(&tmp.path().join("slurm"));
    let sharded = tmp.path().join("sharded");
    let o = cluster
        .cmd(&script("submit-study.sh"))
        .arg(&study)
        .arg(&sharded)
        .args(["--shards", "4", "--hess"])
        .arg(&hess)
        .arg("--wait")
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "the array or its merge failed: {}",
        text(&o)
    );
    let (array, merge) = job_ids(&o);
    let tasks = job_records(&cluster, &array);
    assert_eq!(tasks.len(), 4, "{tasks:?}");
    assert!(
        tasks.iter().all(|(s, e)| s == "COMPLETED" && e == "0:0"),
        "{tasks:?}"
    );
    assert_eq!(
        job_records(&cluster, &merge),
        [("COMPLETED".to_string(), "0:0".to_string())]
    );
    // every task ran its own shard
    let mut shards: Vec<String> = std::fs::read_dir(sharded.join("slurm"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_str()
                .unwrap()
                .starts_with("shard-")
        })
        .map(|p| {
            let log = std::fs::read_to_string(&p).unwrap();
            log.lines()
                .find_map(|l| l.strip_prefix("hess study shard "))
                .unwrap_or_else(|| panic!("{}: {log}", p.display()))
                .split(" on ")
                .next()
                .unwrap()
                .to_string()
        })
        .collect();
    shards.sort();
    assert_eq!(shards, ["0 of 4", "1 of 4", "2 of 4", "3 of 4"]);
    let a = tree(&whole.join("report"));
    let b = tree(&sharded.join("report"));
    assert!(
        a.len() >= 5,
        "{:?}",
        a.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    assert_eq!(
        a.iter().map(|x| &x.0).collect::<Vec<_>>(),
        b.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "{name}: the Slurm merge differs from the unsharded run"
        );
    }

    // a task that fails: the array fails with its exit code, the merge is cancelled
    let fake = tmp.path().join("hess-fails-on-task-2");
    std::fs::write(
        &fake,
        format!(
            "#!/bin/sh\n[ \"$SLURM_ARRAY_TASK_ID\" = 2 ] && exit 3\nexec '{}' \"$@\"\n",
            hess.display()
        ),
    )
    .unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let failing = tmp.path().join("failing");
    let o = cluster
        .cmd(&script("submit-study.sh"))
        .arg(&study)
        .arg(&failing)
        .args(["--shards", "4", "--hess"])
        .arg(&fake)
        .arg("--wait")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let (array, merge) = job_ids(&o);
    let mut tasks = job_records(&cluster, &array);
    tasks.sort();
    assert_eq!(tasks.len(), 4, "{tasks:?}");
    assert_eq!(
        tasks
            .iter()
            .filter(|(s, e)| s == "FAILED" && e == "3:0")
            .count(),
        1,
        "{tasks:?}"
    );
    assert_eq!(
        tasks.iter().filter(|(s, _)| s == "COMPLETED").count(),
        3,
        "{tasks:?}"
    );
    // the merge never ran: cancelled (its dependency can never be met), and no report
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    let state = loop {
        let r = job_records(&cluster, &merge);
        let s = r.first().map(|x| x.0.clone()).unwrap_or_default();
        if s != "PENDING" || std::time::Instant::now() > deadline {
            break s;
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    assert_eq!(state, "CANCELLED", "merge job {merge}");
    assert!(!failing.join("report").exists());
    drop(cluster);
}
