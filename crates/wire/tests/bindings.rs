//! The contract for other languages against Rust's layouts: the committed C header and
//! Python module are the current renderings of `wire::layout` (`WIRE_BLESS=1` writes
//! them again), `CONTRACT.md` shows every layout table, and a C program compiled against
//! the header and Python reading the module report, for every message, the size, the
//! alignment and every field's offset and size that Rust's `core::mem::offset_of!` gives,
//! and every constant and type name.
//!
//! The C compiler is `$CC` (else `cc`), the Python `$CONTRACT_TEST_PYTHON` (else
//! `python3`; `.ci/run` points it at its venv). Under `CI=true` a missing one fails;
//! elsewhere the check says `SKIPPED` on stderr.

use std::path::{Path, PathBuf};
use std::process::Command;

use wire::bindings::{
    c_header, fill_generated, python_module, snake, BLESS_COMMAND, C_HEADER_PATH,
    PYTHON_MODULE_PATH,
};
use wire::layout::{messages, CONSTANTS};

fn crate_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn under_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

/// A check whose tool is missing: a failure under CI, a `SKIPPED` line elsewhere.
fn tool_missing(what: &str) {
    assert!(
        !under_ci(),
        "{what} is not available and CI is set: this layout check must run (.ci/run installs it)"
    );
    eprintln!("SKIPPED: {what} is not available here (under CI=true this fails)");
}

/// A fresh scratch folder under the target's temporary folder.
fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wire-bindings-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// What both programs must print, one line each: `Name size align`,
/// `Name.field offset size`, `const NAME value`, `type Name type_name`.
fn expected_lines() -> Vec<String> {
    let mut v = Vec::new();
    for m in messages() {
        v.push(format!("{} {} {}", m.name, m.size, m.align));
        for f in m.fields {
            v.push(format!("{}.{} {} {}", m.name, f.name, f.offset, f.size));
        }
        v.push(format!("type {} {}", m.name, m.type_name));
    }
    for k in CONSTANTS {
        v.push(format!("const {} {}", k.name, k.value));
    }
    v.sort();
    v
}

fn lines_of(stdout: &[u8]) -> Vec<String> {
    let mut v: Vec<String> = String::from_utf8_lossy(stdout)
        .lines()
        .map(str::to_string)
        .collect();
    v.sort();
    v
}

fn assert_same_lines(who: &str, got: Vec<String>) {
    let want = expected_lines();
    let missing: Vec<&String> = want.iter().filter(|l| !got.contains(l)).collect();
    let extra: Vec<&String> = got.iter().filter(|l| !want.contains(l)).collect();
    assert!(
        missing.is_empty() && extra.is_empty(),
        "{who} disagrees with Rust's layouts:\n  Rust has, {who} not: {missing:?}\n  {who} has, Rust not: {extra:?}"
    );
}

#[test]
fn the_committed_header_and_module_are_the_current_renderings() {
    let bless = std::env::var("WIRE_BLESS").is_ok_and(|v| v == "1");
    for (rel, text) in [
        (C_HEADER_PATH, c_header()),
        (PYTHON_MODULE_PATH, python_module()),
    ] {
        let path = crate_dir().join(rel);
        if bless {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &text).unwrap();
            continue;
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == text,
            "{} is not the rendering of wire::layout: run `{BLESS_COMMAND}` and commit it",
            path.display()
        );
    }
}

#[test]
fn contract_md_shows_every_current_table() {
    let path = crate_dir().join("CONTRACT.md");
    let md = std::fs::read_to_string(&path).unwrap();
    let filled = fill_generated(&md).unwrap_or_else(|e| panic!("CONTRACT.md: {e}"));
    if std::env::var("WIRE_BLESS").is_ok_and(|v| v == "1") {
        std::fs::write(&path, filled).unwrap();
        return;
    }
    for m in messages() {
        assert!(
            md.contains(&format!("<!-- generated: layout {} -->", m.name)),
            "CONTRACT.md has no table of {}",
            m.name
        );
    }
    assert!(
        md == filled,
        "CONTRACT.md's tables are not the current layouts: run `{BLESS_COMMAND}` and commit it"
    );
}

/// A C program that prints every line of [`expected_lines`] from the header.
fn c_program() -> String {
    let mut s =
        String::from("#include <stdio.h>\n#include \"hdd_servo_wire.h\"\n\nint main(void) {\n");
    for m in messages() {
        let t = format!("hdd_wire_{}", snake(m.name));
        let up = snake(m.name).to_ascii_uppercase();
        s += &format!(
            "    printf(\"{} %zu %zu\\n\", sizeof({t}), (size_t)_Alignof({t}));\n",
            m.name
        );
        for f in m.fields {
            s += &format!(
                "    printf(\"{}.{} %zu %zu\\n\", offsetof({t}, {}), sizeof((({t} *)0)->{}));\n",
                m.name, f.name, f.name, f.name
            );
        }
        s += &format!(
            "    printf(\"type {} %s\\n\", HDD_WIRE_{up}_TYPE_NAME);\n",
            m.name
        );
    }
    for k in CONSTANTS {
        s += &format!(
            "    printf(\"const {} %llu\\n\", (unsigned long long)HDD_WIRE_{});\n",
            k.name, k.name
        );
    }
    s + "    return 0;\n}\n"
}

fn runs(program: &str, args: &[&str]) -> bool {
    Command::new(program)
        .args(args)
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn the_c_header_has_rusts_sizes_alignments_offsets_and_constants() {
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    if !runs(&cc, &["--version"]) {
        tool_missing(&format!("a C compiler (`{cc}`)"));
        return;
    }
    let dir = scratch("c");
    let src = dir.join("layout.c");
    std::fs::write(&src, c_program()).unwrap();
    let exe = dir.join("layout");
    let include = crate_dir().join("include");
    let out = Command::new(&cc)
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I"])
        .arg(&include)
        .arg(&src)
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{cc} refused the header (its static assertions check every offset):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = Command::new(&exe).output().unwrap();
    assert!(run.status.success());
    assert_same_lines("the C header", lines_of(&run.stdout));
    let _ = std::fs::remove_dir_all(dir);
}

const PY_PROBE: &str = r#"
import ctypes, struct, sys
sys.path.insert(0, sys.argv[1])
import hdd_servo_wire as w
for cls in w.MESSAGES:
    print(cls.__name__, ctypes.sizeof(cls), ctypes.alignment(cls))
    for name, _ in cls._fields_:
        d = getattr(cls, name)
        print(f"{cls.__name__}.{name}", d.offset, d.size)
    print("type", cls.__name__, cls.type_name())
    assert cls.SIZE == ctypes.sizeof(cls) and cls.ALIGNMENT == ctypes.alignment(cls)
    assert struct.calcsize(cls.STRUCT_FORMAT) == cls.SIZE, cls.STRUCT_FORMAT
    assert len(cls.STRUCT_FORMAT) - 1 == len(cls._fields_), cls.STRUCT_FORMAT
    # Every field at its offset: a value packed by the format reads back by name.
    values = list(range(1, len(cls._fields_) + 1))
    m = cls()
    struct.pack_into(cls.STRUCT_FORMAT, m, 0, *values)
    assert [getattr(m, n) for n, _ in cls._fields_] == values, cls.__name__
for name in sys.argv[2:]:
    print("const", name, int(getattr(w, name)))
"#;

#[test]
fn the_python_structures_have_rusts_sizes_alignments_offsets_and_constants() {
    let python = std::env::var("CONTRACT_TEST_PYTHON").unwrap_or_else(|_| "python3".into());
    if !runs(&python, &["-c", "import ctypes"]) {
        tool_missing(&format!(
            "Python with ctypes (`{python}`; set CONTRACT_TEST_PYTHON)"
        ));
        return;
    }
    let module_dir = crate_dir().join(Path::new(PYTHON_MODULE_PATH).parent().unwrap());
    let out = Command::new(&python)
        .args(["-c", PY_PROBE])
        .arg(&module_dir)
        .args(CONSTANTS.iter().map(|k| k.name))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "Python could not read the module:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_same_lines("the Python module", lines_of(&out.stdout));
}
