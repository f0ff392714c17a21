//! The contract for other languages, rendered from [`crate::layout`]: the C header
//! (`include/hdd_servo_wire.h`), the Python module of `ctypes` structures
//! (`python/hdd_servo_wire.py`) and the layout tables of `CONTRACT.md`.
//!
//! The files beside this crate are these renderings, committed; the test
//! `tests/bindings.rs` checks that they are current (`WIRE_BLESS=1 cargo test -p wire
//! --test bindings` writes them again), compiles a C program against the header and runs
//! Python against the module, and compares every size, alignment and offset they report
//! with Rust's.

use std::fmt::Write as _;

use crate::layout::{messages, plain, MessageLayout, CONSTANTS};
use crate::names::{PLANT_ROLE, SERVICE_PREFIX, SERVO_ROLE};
use crate::CONTRACT_VERSION;

/// Where the C header lives, relative to the crate.
pub const C_HEADER_PATH: &str = "include/hdd_servo_wire.h";
/// Where the Python module lives, relative to the crate.
pub const PYTHON_MODULE_PATH: &str = "python/hdd_servo_wire.py";
/// The command that writes both files again.
pub const BLESS_COMMAND: &str = "WIRE_BLESS=1 cargo test -p wire --test bindings";

/// `PositionSample` → `position_sample`.
pub fn snake(name: &str) -> String {
    let mut s = String::new();
    for (i, ch) in name.chars().enumerate() {
        if ch.is_ascii_uppercase() {
            if i > 0 {
                s.push('_');
            }
            s.push(ch.to_ascii_lowercase());
        } else {
            s.push(ch);
        }
    }
    s
}

/// `text` in lines of at most `width` characters, each starting with `prefix`.
fn wrap(text: &str, prefix: &str, width: usize) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && prefix.len() + line.len() + 1 + word.chars().count() > width {
            out += prefix;
            out += &line;
            out.push('\n');
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line += word;
    }
    if !line.is_empty() {
        out += prefix;
        out += &line;
        out.push('\n');
    }
    out
}

fn generated_note(prefix: &str, what: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{prefix}GENERATED from the Rust layouts of crates/wire ({what}): do not edit."
    );
    let _ = writeln!(
        s,
        "{prefix}Regenerate with `{BLESS_COMMAND}`; a test fails while this file is stale."
    );
    let _ = writeln!(
        s,
        "{prefix}The contract in words, byte for byte: crates/wire/CONTRACT.md."
    );
    s
}

/// The C header: every constant, the service and node names, and one struct per message
/// with a static assertion of its size and of every offset.
pub fn c_header() -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "/* hdd_servo_wire.h: the hdd-dual-stage wire contract v{CONTRACT_VERSION}, for C and C++."
    );
    s += " *\n";
    s += &generated_note(" * ", "wire::bindings::c_header");
    s += " *\n";
    s += &wrap(
        "Each message lies in iceoryx2's shared memory exactly as the struct below: \
         naturally aligned, no padding, host byte order (little-endian on every host the \
         project runs on). Open the services with iceoryx2 0.10's C or C++ binding, with the \
         type name, size and alignment given here and the quality of service of \
         CONTRACT.md (the HDD_WIRE_* numbers below).",
        " * ",
        88,
    );
    s += " */\n#ifndef HDD_SERVO_WIRE_H\n#define HDD_SERVO_WIRE_H\n\n";
    s += "#include <stddef.h>\n#include <stdint.h>\n\n";
    s += "#ifdef __cplusplus\n#define HDD_WIRE_STATIC_ASSERT(cond, msg) static_assert(cond, msg)\n";
    s += "extern \"C\" {\n#else\n#define HDD_WIRE_STATIC_ASSERT(cond, msg) _Static_assert(cond, msg)\n#endif\n\n";
    for k in CONSTANTS {
        let _ = writeln!(s, "/* {} */", k.doc);
        let _ = writeln!(s, "#define HDD_WIRE_{} {}u", k.name, k.value);
    }
    s += "\n/* Service names are \"hdd-servo/{instance}/{topic}\"; node names \"{role}.{instance}\". */\n";
    let _ = writeln!(s, "#define HDD_WIRE_SERVICE_PREFIX \"{SERVICE_PREFIX}\"");
    let _ = writeln!(s, "#define HDD_WIRE_SERVO_ROLE \"{SERVO_ROLE}\"");
    let _ = writeln!(s, "#define HDD_WIRE_PLANT_ROLE \"{PLANT_ROLE}\"");
    for m in messages() {
        s += &c_struct(&m);
    }
    s += "\n#ifdef __cplusplus\n}\n#endif\n\n#endif /* HDD_SERVO_WIRE_H */\n";
    s
}

/// `text` as a C comment at `indent`: `/* … */` on one line, or `/*` lines ` * ` `*/`.
fn c_comment(text: &str, indent: &str) -> String {
    let one = format!("{indent}/* {text} */");
    if one.chars().count() <= 88 {
        return one + "\n";
    }
    format!(
        "{indent}/*\n{}{indent} */\n",
        wrap(text, &format!("{indent} * "), 88)
    )
}

fn c_struct(m: &MessageLayout) -> String {
    let tag = format!("hdd_wire_{}", snake(m.name));
    let upper = format!("HDD_WIRE_{}", snake(m.name).to_ascii_uppercase());
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n/* {}: {} bytes, alignment {}.",
        m.name, m.size, m.align
    );
    s += &wrap(&plain(m.doc), " * ", 88);
    s += " */\n";
    let _ = writeln!(s, "#define {upper}_TYPE_NAME \"{}\"", m.type_name);
    let _ = writeln!(s, "#define {upper}_TOPIC \"{}\"", m.topic.as_str());
    let _ = writeln!(
        s,
        "#define {upper}_MAX_PUBLISHERS {}u",
        m.topic.max_publishers()
    );
    let _ = writeln!(
        s,
        "#define {upper}_SUBSCRIBER_MAX_BUFFER_SIZE {}u",
        m.topic.max_buffer()
    );
    let _ = writeln!(s, "typedef struct {tag} {{");
    for f in m.fields {
        let head = format!("offset {}, {} bytes: ", f.offset, f.size);
        s += &c_comment(&format!("{head}{}", plain(f.doc)), "    ");
        let _ = writeln!(s, "    {} {};", f.scalar.c(), f.name);
    }
    let _ = writeln!(s, "}} {tag};");
    let _ = writeln!(
        s,
        "HDD_WIRE_STATIC_ASSERT(sizeof({tag}) == {}, \"{} is {} bytes\");",
        m.size, m.name, m.size
    );
    for f in m.fields {
        let _ = writeln!(
            s,
            "HDD_WIRE_STATIC_ASSERT(offsetof({tag}, {}) == {}, \"{}.{} at {}\");",
            f.name, f.offset, m.name, f.name, f.offset
        );
    }
    s
}

/// The Python module: every constant, `service_name` and `node_name`, and one
/// `ctypes.Structure` per message with the `type_name()` iceoryx2's Python binding
/// matches on.
pub fn python_module() -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\"\"\"The hdd-dual-stage wire contract v{CONTRACT_VERSION}: ctypes structures and constants.\n"
    );
    s += &generated_note("", "wire::bindings::python_module");
    s.push('\n');
    s += &wrap(
        "Each class is a ctypes.Structure with the Rust message's fields, sizes and offsets, \
         and the type_name() that iceoryx2's Python binding (PyPI iceoryx2 0.10.0) compares \
         with the Rust type's: pass the class to \
         node.service_builder(name).publish_subscribe(cls), with the quality of service of \
         CONTRACT.md (the numbers below).",
        "",
        88,
    );
    s += "\"\"\"\n\nimport ctypes\n\n";
    for k in CONSTANTS {
        s += &wrap(k.doc, "# ", 88);
        let _ = writeln!(s, "{} = {}", k.name, k.value);
    }
    let _ = writeln!(
        s,
        "\n# Service names are \"hdd-servo/{{instance}}/{{topic}}\"."
    );
    let _ = writeln!(s, "SERVICE_PREFIX = \"{SERVICE_PREFIX}\"");
    let _ = writeln!(
        s,
        "# Node names are \"{{role}}.{{instance}}\": a servo's role is \"servo\"."
    );
    let _ = writeln!(s, "SERVO_ROLE = \"{SERVO_ROLE}\"");
    let _ = writeln!(s, "PLANT_ROLE = \"{PLANT_ROLE}\"");
    s += "\n\ndef service_name(instance: str, topic: str) -> str:\n";
    s += "    \"\"\"The service of `topic` on `instance`: hdd-servo/{instance}/{topic}.\"\"\"\n";
    s += "    return f\"{SERVICE_PREFIX}/{instance}/{topic}\"\n";
    s += "\n\ndef node_name(role: str, instance: str) -> str:\n";
    s += "    \"\"\"The iceoryx2 node name of `role` on `instance`: {role}.{instance}.\"\"\"\n";
    s += "    return f\"{role}.{instance}\"\n";
    for m in messages() {
        s += &py_class(&m);
    }
    let names: Vec<&str> = messages().iter().map(|m| m.name).collect();
    let _ = writeln!(s, "\n\nMESSAGES = ({})", names.join(", "));
    s
}

fn py_class(m: &MessageLayout) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\n\nclass {}(ctypes.Structure):", m.name);
    s += "    \"\"\"";
    let wrapped = wrap(&plain(m.doc), "    ", 88);
    s += wrapped.trim_start();
    let _ = writeln!(s, "\n    {} bytes, alignment {}.", m.size, m.align);
    s += "    \"\"\"\n\n    _fields_ = [\n";
    for f in m.fields {
        let head = format!("offset {}, {} bytes: ", f.offset, f.size);
        s += &wrap(&format!("{head}{}", plain(f.doc)), "        # ", 88);
        let _ = writeln!(s, "        (\"{}\", {}),", f.name, f.scalar.ctypes());
    }
    s += "    ]\n";
    let _ = writeln!(s, "    TOPIC = \"{}\"", m.topic.as_str());
    let _ = writeln!(s, "    TYPE_NAME = \"{}\"", m.type_name);
    let _ = writeln!(s, "    SIZE = {}", m.size);
    let format: String = m.fields.iter().map(|f| f.scalar.struct_char()).collect();
    let _ = writeln!(
        s,
        "    # The fields in order for struct.pack_into/unpack_from (no padding)."
    );
    let _ = writeln!(s, "    STRUCT_FORMAT = \"<{format}\"");
    let _ = writeln!(s, "    ALIGNMENT = {}", m.align);
    let _ = writeln!(s, "    MAX_PUBLISHERS = {}", m.topic.max_publishers());
    let _ = writeln!(
        s,
        "    SUBSCRIBER_MAX_BUFFER_SIZE = {}",
        m.topic.max_buffer()
    );
    s += "\n    @staticmethod\n    def type_name() -> str:\n";
    let _ = writeln!(s, "        return \"{}\"", m.type_name);
    s
}

/// A table cell: plain text with `|` escaped.
fn cell(text: &str) -> String {
    plain(text).replace('|', "\\|")
}

/// The layout table of one message as `CONTRACT.md` shows it.
pub fn markdown_table(m: &MessageLayout) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "`{}`: {} bytes, alignment {}, type name `{}`, service `hdd-servo/{{instance}}/{}`.\n",
        m.name,
        m.size,
        m.align,
        m.type_name,
        m.topic.as_str()
    );
    s += "| offset | size | type | field | meaning [unit] |\n|---:|---:|---|---|---|\n";
    for f in m.fields {
        let _ = writeln!(
            s,
            "| {} | {} | {} | `{}` | {} |",
            f.offset,
            f.size,
            f.scalar.rust(),
            f.name,
            cell(f.doc)
        );
    }
    s
}

/// The constants as `CONTRACT.md` lists them.
pub fn markdown_constants() -> String {
    let mut s = String::from("| name | value | meaning |\n|---|---:|---|\n");
    for k in CONSTANTS {
        let _ = writeln!(s, "| `{}` | {} | {} |", k.name, k.value, cell(k.doc));
    }
    s
}

/// The type names, sizes and alignments as `CONTRACT.md` lists them.
pub fn markdown_types() -> String {
    let mut s = String::from("| message | type name | size | alignment |\n|---|---|---:|---:|\n");
    for m in messages() {
        let _ = writeln!(
            s,
            "| `{}` | `{}` | {} | {} |",
            m.name, m.type_name, m.size, m.align
        );
    }
    s
}

/// The quality of service of every publish-subscribe service, as `CONTRACT.md` lists it.
pub fn markdown_qos() -> String {
    use crate::names::{
        HISTORY_SIZE, MAX_NODES, MAX_SUBSCRIBERS, SAFE_OVERFLOW, SUBSCRIBER_MAX_BORROWED_SAMPLES,
    };
    let ms = messages();
    let mut s = String::from("| setting |");
    for m in &ms {
        let _ = write!(s, " `{}` |", m.topic.as_str());
    }
    s += "\n|---|";
    s += &"---:|".repeat(ms.len());
    s.push('\n');
    let mut row = |name: &str, value: &dyn Fn(&MessageLayout) -> String| {
        let _ = write!(s, "| `{name}` |");
        for m in &ms {
            let _ = write!(s, " {} |", value(m));
        }
        s.push('\n');
    };
    row("max_publishers", &|m| m.topic.max_publishers().to_string());
    row("max_subscribers", &|_| MAX_SUBSCRIBERS.to_string());
    row("subscriber_max_buffer_size", &|m| {
        m.topic.max_buffer().to_string()
    });
    row("subscriber_max_borrowed_samples", &|_| {
        SUBSCRIBER_MAX_BORROWED_SAMPLES.to_string()
    });
    row("history_size", &|_| HISTORY_SIZE.to_string());
    row("enable_safe_overflow", &|_| SAFE_OVERFLOW.to_string());
    row("max_nodes", &|_| MAX_NODES.to_string());
    s
}

/// The rendering a `CONTRACT.md` marker `<!-- generated: KEY -->` stands for: `constants`,
/// `types`, `qos` or `layout NAME`; `None` for a key it does not know.
pub fn generated_block(key: &str) -> Option<String> {
    match key {
        "constants" => Some(markdown_constants()),
        "types" => Some(markdown_types()),
        "qos" => Some(markdown_qos()),
        _ => {
            let name = key.strip_prefix("layout ")?;
            messages()
                .iter()
                .find(|m| m.name == name)
                .map(markdown_table)
        }
    }
}

/// `md` with the text between each `<!-- generated: KEY -->` line and the next
/// `<!-- end generated -->` line replaced by [`generated_block`] of KEY; an error names
/// a key it does not know or a marker left open.
pub fn fill_generated(md: &str) -> Result<String, String> {
    const OPEN: &str = "<!-- generated: ";
    const CLOSE: &str = "<!-- end generated -->";
    let mut out = String::new();
    let mut lines = md.split_inclusive('\n');
    while let Some(line) = lines.next() {
        out += line;
        let Some(key) = line
            .trim_end()
            .strip_prefix(OPEN)
            .and_then(|k| k.strip_suffix(" -->"))
        else {
            continue;
        };
        let block = generated_block(key).ok_or_else(|| format!("unknown block `{key}`"))?;
        out += &block;
        loop {
            match lines.next() {
                Some(l) if l.trim_end() == CLOSE => {
                    out += l;
                    break;
                }
                Some(_) => {}
                None => return Err(format!("block `{key}` has no `{CLOSE}`")),
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_lines_are_rendered_as_meant() {
        assert_eq!(snake("PositionSample"), "position_sample");
        assert_eq!(snake("Command"), "command");
        assert_eq!(wrap("a b c", "# ", 5), "# a b\n# c\n");
        let h = c_header();
        assert!(h.contains("#define HDD_WIRE_FLAG_LAST 1u"), "{h}");
        assert!(h.contains("    double y_meas_um;"), "{h}");
        let p = python_module();
        assert!(
            p.contains("        (\"y_meas_um\", ctypes.c_double),"),
            "{p}"
        );
        assert!(markdown_table(&messages()[1]).contains("| 8 | 8 | f64 | `u_vcm_v` |"));
    }
}
