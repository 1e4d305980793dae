//! launch/two-hosts.sh end to end: the pipeline across two network namespaces over zenoh, with a
//! link fault (veth down for 1 s) and a kill + restart of the export gateway. The run must end
//! complete except for the gap the gateways explain: every radar sample is either republished on
//! the track host or counted as dropped by the gateways (forwarded + dropped = published), every
//! estimator misses exactly the dropped samples, and the link latency is reported. Nothing may be
//! left behind (namespaces, processes).
//!
//! Needs root and iproute2 (`ip netns`); without them the test says that it skips and passes
//! without running anything (it never fakes a result). Uses only std and tempfile: the report is
//! read with the small JSON reader below.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeMap;
use std::process::Command;

/// A JSON value (enough for the report).
#[derive(Debug, Clone, PartialEq)]
enum Json {
    Null,
    Bool(bool),
    Num(f64),
    Str(String),
    Arr(Vec<Json>),
    Obj(BTreeMap<String, Json>),
}

impl Json {
    fn get(&self, key: &str) -> &Json {
        match self {
            Json::Obj(m) => m.get(key).unwrap_or(&Json::Null),
            _ => &Json::Null,
        }
    }
    fn num(&self) -> Option<f64> {
        match self {
            Json::Num(v) => Some(*v),
            _ => None,
        }
    }
    fn int(&self) -> u64 {
        let v = self
            .num()
            .unwrap_or_else(|| panic!("not a number: {self:?}"));
        assert!(v >= 0.0 && v.fract() == 0.0, "not a count: {v}");
        v as u64
    }
}

struct Reader<'a> {
    s: &'a [u8],
    i: usize,
}

impl Reader<'_> {
    fn ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }
    fn eat(&mut self, c: u8) -> Result<(), String> {
        self.ws();
        if self.s.get(self.i) == Some(&c) {
            self.i += 1;
            Ok(())
        } else {
            Err(format!("expected '{}' at byte {}", c as char, self.i))
        }
    }
    fn string(&mut self) -> Result<String, String> {
        self.eat(b'"')?;
        let mut out = String::new();
        loop {
            let c = *self.s.get(self.i).ok_or("unterminated string")?;
            self.i += 1;
            match c {
                b'"' => return Ok(out),
                b'\\' => {
                    let e = *self.s.get(self.i).ok_or("bad escape")?;
                    self.i += 1;
                    match e {
                        b'u' => {
                            let hex = std::str::from_utf8(
                                self.s.get(self.i..self.i + 4).ok_or("bad \\u")?,
                            )
                            .map_err(|e| e.to_string())?;
                            let code = u32::from_str_radix(hex, 16).map_err(|e| e.to_string())?;
                            out.push(char::from_u32(code).unwrap_or('?'));
                            self.i += 4;
                        }
                        b'n' => out.push('\n'),
                        b't' => out.push('\t'),
                        other => out.push(other as char),
                    }
                }
                _ => {
                    // Copy one UTF-8 sequence.
                    let start = self.i - 1;
                    let mut end = self.i;
                    while end < self.s.len() && (self.s[end] & 0xC0) == 0x80 {
                        end += 1;
                    }
                    out.push_str(
                        std::str::from_utf8(&self.s[start..end]).map_err(|e| e.to_string())?,
                    );
                    self.i = end;
                }
            }
        }
    }
    fn value(&mut self) -> Result<Json, String> {
        self.ws();
        match self.s.get(self.i).copied().ok_or("unexpected end")? {
            b'{' => {
                self.i += 1;
                let mut m = BTreeMap::new();
                self.ws();
                if self.s.get(self.i) == Some(&b'}') {
                    self.i += 1;
                    return Ok(Json::Obj(m));
                }
                loop {
                    let k = self.string()?;
                    self.eat(b':')?;
                    m.insert(k, self.value()?);
                    self.ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(b'}') => {
                            self.i += 1;
                            return Ok(Json::Obj(m));
                        }
                        _ => return Err(format!("bad object at byte {}", self.i)),
                    }
                }
            }
            b'[' => {
                self.i += 1;
                let mut v = Vec::new();
                self.ws();
                if self.s.get(self.i) == Some(&b']') {
                    self.i += 1;
                    return Ok(Json::Arr(v));
                }
                loop {
                    v.push(self.value()?);
                    self.ws();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(b']') => {
                            self.i += 1;
                            return Ok(Json::Arr(v));
                        }
                        _ => return Err(format!("bad array at byte {}", self.i)),
                    }
                }
            }
            b'"' => self.string().map(Json::Str),
            b't' | b'f' | b'n' => {
                for (word, v) in [
                    ("true", Json::Bool(true)),
                    ("false", Json::Bool(false)),
                    ("null", Json::Null),
                ] {
                    if self.s[self.i..].starts_with(word.as_bytes()) {
                        self.i += word.len();
                        return Ok(v);
                    }
                }
                Err(format!("bad literal at byte {}", self.i))
            }
            _ => {
                let start = self.i;
                while self.i < self.s.len() && b"+-0123456789.eE".contains(&self.s[self.i]) {
                    self.i += 1;
                }
                let text =
                    std::str::from_utf8(&self.s[start..self.i]).map_err(|e| e.to_string())?;
                text.parse()
                    .map(Json::Num)
                    .map_err(|_| format!("bad number '{text}'"))
            }
        }
    }
}

fn parse(text: &str) -> Result<Json, String> {
    let mut r = Reader {
        s: text.as_bytes(),
        i: 0,
    };
    let v = r.value()?;
    r.ws();
    if r.i != r.s.len() {
        return Err(format!("trailing bytes at {}", r.i));
    }
    Ok(v)
}

#[test]
fn the_json_reader_reads_what_python_writes() {
    let v = parse(r#"{"a": [1, -2.5e3, null], "b": {"c": true, "d": "x\"\u00e9"}, "e": []}"#)
        .expect("valid");
    assert_eq!(
        v.get("a"),
        &Json::Arr(vec![Json::Num(1.0), Json::Num(-2500.0), Json::Null])
    );
    assert_eq!(v.get("b").get("c"), &Json::Bool(true));
    assert_eq!(v.get("b").get("d"), &Json::Str("x\"é".into()));
    assert!(parse("{").is_err());
    assert!(parse("[1] 2").is_err());
}

/// Why this machine cannot run the test, if it cannot.
fn cannot_run() -> Option<String> {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let uid = status
        .lines()
        .find(|l| l.starts_with("Uid:"))
        .and_then(|l| l.split_whitespace().nth(2))
        .unwrap_or("?");
    if uid != "0" {
        return Some(format!("not root (effective uid {uid})"));
    }
    match Command::new("ip").args(["netns", "list"]).output() {
        Ok(o) if o.status.success() => None,
        Ok(o) => Some(format!(
            "'ip netns list' failed: {}",
            String::from_utf8_lossy(&o.stderr)
        )),
        Err(e) => Some(format!("no 'ip' command: {e}")),
    }
}

fn leftovers(tag: &str) -> Vec<String> {
    let mut left = Vec::new();
    if let Ok(o) = Command::new("ip").args(["netns", "list"]).output() {
        for l in String::from_utf8_lossy(&o.stdout).lines() {
            if l.contains(tag) {
                left.push(format!("namespace {l}"));
            }
        }
    }
    if let Ok(dir) = std::fs::read_dir("/proc") {
        for e in dir.flatten() {
            let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
            let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
            if cmd.contains(&format!("--run-id {tag}-")) {
                left.push(format!(
                    "process {}: {cmd}",
                    e.file_name().to_string_lossy()
                ));
            }
        }
    }
    left
}

#[test]
fn two_hosts_over_zenoh_survive_a_link_fault_and_a_gateway_restart() {
    if let Some(why) = cannot_run() {
        println!("two_hosts: SKIPPED, this environment cannot create network namespaces: {why}");
        return;
    }
    // The script finds the binaries in target/release (it builds them too, a no-op then).
    pipeline_tests::binaries();

    let tmp = tempfile::tempdir().expect("temp dir");
    let tag = format!("t2h{}", std::process::id());
    let json = tmp.path().join("two-hosts.json");
    let result = Command::new("bash")
        .arg(pipeline_tests::workspace().join("launch/two-hosts.sh"))
        .args([
            "--duration",
            "4",
            "--link-fault",
            "--gateway-restart",
            "--no-build",
        ])
        .args(["--run-id", &tag, "--json"])
        .arg(&json)
        .arg("--out")
        .arg(tmp.path().join("out"))
        .output()
        .expect("running two-hosts.sh");
    let stdout = String::from_utf8_lossy(&result.stdout);
    let stderr = String::from_utf8_lossy(&result.stderr);
    if result.status.code() == Some(3) && stderr.contains("SKIP") {
        println!("two_hosts: SKIPPED by the script: {stderr}");
        return;
    }
    let context = format!(
        "exit {:?}\nstdout:\n{stdout}\nstderr:\n{stderr}",
        result.status.code()
    );
    let text =
        std::fs::read_to_string(&json).unwrap_or_else(|e| panic!("no report ({e}): {context}"));
    let r = parse(&text).unwrap_or_else(|e| panic!("report is not JSON ({e}): {text}"));
    let ctx = format!("{context}\nreport:\n{text}");
    println!("{stdout}");

    assert_eq!(result.status.code(), Some(0), "{ctx}");
    assert_eq!(
        r.get("complete_except_gateway_gap"),
        &Json::Bool(true),
        "{ctx}"
    );
    assert_eq!(r.get("failures"), &Json::Arr(vec![]), "{ctx}");
    // 4 s at 1 kHz: seqs 0..=4000.
    let published = r.get("radar_samples").int();
    assert_eq!(published, 4001, "{ctx}");
    let forwarded = r.get("forwarded").int();
    let dropped = r.get("dropped_by_gateway").int();
    assert_eq!(
        forwarded + dropped,
        published,
        "forwarded + dropped = published: {ctx}"
    );
    // Both faults cost samples, and every lost one is attributed to a cause.
    let drops = r.get("drops");
    assert_eq!(drops.get("unattributed").num(), Some(0.0), "{ctx}");
    assert!(
        drops.get("restart_gap").int() > 0,
        "the export was down 0.3 s: {ctx}"
    );
    assert!(
        drops.get("stale").int() + drops.get("link_lost").int() > 0,
        "the link was down 1 s: {ctx}"
    );
    let causes: u64 = [
        "export_side",
        "link_lost",
        "restart_gap",
        "head_gap",
        "tail_gap",
        "stale",
    ]
    .iter()
    .chain(&["queue_full", "republish_failed"])
    .map(|k| drops.get(k).int())
    .sum();
    assert_eq!(causes, dropped, "{ctx}");
    // The monitor's missing seqs are exactly what the gateways could not forward.
    let Json::Obj(ests) = r.get("estimators") else {
        panic!("no estimators: {ctx}")
    };
    assert_eq!(
        ests.keys().collect::<Vec<_>>(),
        ["ekf", "ycoo-robust"],
        "{ctx}"
    );
    for (name, e) in ests {
        assert_eq!(e.get("missing").int(), dropped, "{name}: {ctx}");
        assert_eq!(e.get("estimates").int(), forwarded, "{name}: {ctx}");
        assert_eq!(e.get("duplicates").int(), 0, "{name}: {ctx}");
        // The estimators and the radar have different host ids: the monitor measured their
        // latency through the payloads' CLOCK_REALTIME, not by mixing two hosts' monotonic clocks.
        assert_eq!(
            e.get("latency_clock"),
            &Json::Str("realtime-cross-host".into()),
            "{name}: {ctx}"
        );
        assert!(
            e.get("latency_us").get("p50").num().is_some(),
            "{name}: {ctx}"
        );
    }
    let link = r.get("link_latency_us");
    assert!(link.get("p50").num().is_some_and(|v| v > 0.0), "{ctx}");
    assert!(link.get("p99").num().is_some(), "{ctx}");
    assert!(link.get("count").int() > 0, "{ctx}");
    // CPU on both sides.
    let cpu = r.get("gateway_cpu_percent");
    assert!(cpu.get("track_host").num().is_some(), "{ctx}");
    // The killed export writes no summary: the restarted one reports its host.
    assert!(
        matches!(cpu.get("radar_host"), Json::Arr(v) if !v.is_empty()),
        "{ctx}"
    );
    let left = leftovers(&tag);
    assert!(left.is_empty(), "left behind: {left:?}");
}
