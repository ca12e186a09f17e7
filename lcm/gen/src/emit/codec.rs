//! The bodies of the generated `impl ::lcm::Message`: encode (dimension checks first, then
//! members in order), decode (bounded by `check_count` before any allocation) and body length.

use super::Ctx;
use super::names::ident;
use super::out::Out;
use crate::ir::{Dim, DimMode, Member, Primitive, Struct, TypeRef};

/// An expression for a value: a place (`self.x`) or a reference from an iterator (`e0`).
#[derive(Clone)]
struct Expr {
    text: String,
    is_ref: bool,
}

impl Expr {
    fn place(text: String) -> Self {
        Self {
            text,
            is_ref: false,
        }
    }
    fn elem(level: usize) -> Self {
        Self {
            text: format!("e{level}"),
            is_ref: true,
        }
    }
    fn by_ref(&self) -> String {
        if self.is_ref {
            self.text.clone()
        } else {
            format!("&{}", self.text)
        }
    }
    fn by_val(&self) -> String {
        if self.is_ref {
            format!("*{}", self.text)
        } else {
            self.text.clone()
        }
    }
}

fn put_fn(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "put_i8",
        Primitive::Int16 => "put_i16",
        Primitive::Int32 => "put_i32",
        Primitive::Int64 => "put_i64",
        Primitive::Byte => "put_u8",
        Primitive::Boolean => "put_bool",
        Primitive::Float => "put_f32",
        Primitive::Double => "put_f64",
        Primitive::String => "put_string",
    }
}

fn get_fn(p: Primitive) -> &'static str {
    match p {
        Primitive::Int8 => "get_i8",
        Primitive::Int16 => "get_i16",
        Primitive::Int32 => "get_i32",
        Primitive::Int64 => "get_i64",
        Primitive::Byte => "get_u8",
        Primitive::Boolean => "get_bool",
        Primitive::Float => "get_f32",
        Primitive::Double => "get_f64",
        Primitive::String => "get_string",
    }
}

fn is_byte(m: &Member) -> bool {
    m.ty == TypeRef::Primitive(Primitive::Byte)
}

/// Size of one element when every element has the same size (no strings, structs or `Vec`s).
fn fixed_elem_size(m: &Member, dims: &[Dim]) -> Option<usize> {
    let TypeRef::Primitive(p) = m.ty else {
        return None;
    };
    if p == Primitive::String {
        return None;
    }
    dims.iter()
        .try_fold(p.min_size(), |acc, d| acc.checked_mul(d.const_len()?))
}

/// Local holding a dimension member's value as i64 (`d_n`), set up by the encode prologue.
fn dim_local(d: &Dim) -> String {
    format!("d_{}", d.size_text)
}

/// The dimension members the struct's arrays use, first use first.
fn dim_members(s: &Struct) -> Vec<&Member> {
    let mut out: Vec<&Member> = Vec::new();
    for m in &s.members {
        for d in m.dims.iter().filter(|d| d.mode == DimMode::Var) {
            if out.iter().any(|o| o.name == d.size_text) {
                continue;
            }
            if let Some(dm) = s.members.iter().find(|x| x.name == d.size_text) {
                out.push(dm);
            }
        }
    }
    out
}

fn as_i64(m: &Member, value: &str) -> String {
    if m.ty == TypeRef::Primitive(Primitive::Int64) {
        value.to_owned()
    } else {
        format!("i64::from({value})")
    }
}

pub fn encode_body(s: &Struct, out: &mut Out) {
    let w = if s.members.is_empty() { "_w" } else { "w" };
    out.open(&format!(
        "fn encode_body(&self, {w}: &mut ::lcm::Writer<'_>) -> ::core::result::Result<(), ::lcm::EncodeError> {{"
    ));
    for dm in dim_members(s) {
        let local = format!("d_{}", dm.name);
        out.line(&format!(
            "let {local} = {};",
            as_i64(dm, &format!("self.{}", ident(&dm.name)))
        ));
        out.open(&format!("if {local} < 0 {{"));
        out.line(&format!(
            "return Err(::lcm::EncodeError::NegativeDimension {{ field: \"{}\", value: {local} }});",
            dm.name
        ));
        out.close("}");
    }
    for m in &s.members {
        let place = Expr::place(format!("self.{}", ident(&m.name)));
        check_lengths(m, &m.dims, &place, 0, out);
    }
    for m in &s.members {
        let place = Expr::place(format!("self.{}", ident(&m.name)));
        encode_value(m, &m.dims, &place, 0, out);
    }
    out.line("Ok(())");
    out.close("}");
}

fn check_lengths(m: &Member, dims: &[Dim], e: &Expr, level: usize, out: &mut Out) {
    let Some((d, rest)) = dims.split_first() else {
        return;
    };
    if d.mode == DimMode::Var {
        let local = dim_local(d);
        out.open(&format!(
            "if usize::try_from({local}).ok() != Some({}.len()) {{",
            e.text
        ));
        out.line(&format!(
            "return Err(::lcm::EncodeError::LengthMismatch {{ field: \"{}\", expected: {local}, actual: {}.len() }});",
            m.name, e.text
        ));
        out.close("}");
    }
    if rest.iter().any(|d| d.mode == DimMode::Var) {
        out.open(&format!("for e{level} in {}.iter() {{", e.text));
        check_lengths(m, rest, &Expr::elem(level), level + 1, out);
        out.close("}");
    }
}

fn encode_value(m: &Member, dims: &[Dim], e: &Expr, level: usize, out: &mut Out) {
    match dims {
        [] => match &m.ty {
            TypeRef::Primitive(Primitive::String) => {
                out.line(&format!("w.put_string({})?;", e.by_ref()));
            }
            TypeRef::Primitive(p) => out.line(&format!("w.{}({});", put_fn(*p), e.by_val())),
            TypeRef::Struct(_) => {
                out.line(&format!("::lcm::Message::encode_body({}, w)?;", e.by_ref()));
            }
        },
        [_] if is_byte(m) => out.line(&format!("w.put_bytes({});", e.by_ref())),
        [_, rest @ ..] => {
            out.open(&format!("for e{level} in {}.iter() {{", e.text));
            encode_value(m, rest, &Expr::elem(level), level + 1, out);
            out.close("}");
        }
    }
}

/// Where a decoded value goes.
enum Sink {
    /// `let m_x: T = value;`
    Let(String, String),
    /// `*e0 = value;`
    Assign(String),
    /// `a0.push(value);`
    Push(String),
}

impl Sink {
    fn wrap(&self) -> (String, &'static str) {
        match self {
            Sink::Let(name, ty) => (format!("let {name}: {ty} = "), ";"),
            Sink::Assign(place) => (format!("*{place} = "), ";"),
            Sink::Push(vec) => (format!("{vec}.push("), ");"),
        }
    }
}

pub fn decode_body(ctx: &Ctx<'_>, s: &Struct, out: &mut Out) {
    let r = if s.members.is_empty() { "_r" } else { "r" };
    out.open(&format!(
        "fn decode_body({r}: &mut ::lcm::Reader<'_>) -> ::core::result::Result<Self, ::lcm::DecodeError> {{"
    ));
    if ctx.min_size(&s.full_name()) > 0 {
        // One check up front makes truncated input fail before any fixed array is built.
        out.open("if r.remaining() < <Self as ::lcm::Message>::MIN_BODY_SIZE {");
        out.line("return Err(::lcm::DecodeError::Truncated {");
        out.line("    offset: r.position(),");
        out.line("    needed: <Self as ::lcm::Message>::MIN_BODY_SIZE - r.remaining(),");
        out.line("});");
        out.close("}");
    }
    for m in &s.members {
        let sink = Sink::Let(format!("m_{}", m.name), ctx.rust_type(m, &m.dims));
        decode_value(ctx, s, m, &m.dims, 0, &sink, out);
    }
    if s.members.is_empty() {
        out.line("Ok(Self {})");
    } else {
        out.open("Ok(Self {");
        for m in &s.members {
            out.line(&format!("{}: m_{},", ident(&m.name), m.name));
        }
        out.close("})");
    }
    out.close("}");
}

/// Minimum encoded size of one element below `dims`, as an expression. Variable dimensions
/// below are already decoded (they are earlier members), so their values tighten the bound:
/// `m[rows][cols]` checks `rows` against `cols * 8` bytes per row before allocating any row.
fn elem_min_size(ctx: &Ctx<'_>, s: &Struct, m: &Member, dims: &[Dim]) -> String {
    let base = match &m.ty {
        TypeRef::Primitive(p) => p.min_size(),
        TypeRef::Struct(name) => ctx.min_size(name),
    };
    let mut fixed = base;
    let mut runtime = Vec::new();
    for d in dims {
        match d.mode {
            DimMode::Const => fixed = fixed.saturating_mul(d.const_len().unwrap_or(0)),
            DimMode::Var => {
                let dm = s.members.iter().find(|x| x.name == d.size_text);
                // A negative count makes this 0 here; its own check_count rejects it later.
                runtime.push(match dm {
                    Some(dm) => format!("usize::try_from(m_{}).unwrap_or(0)", dm.name),
                    None => "0".to_owned(),
                });
            }
        }
    }
    if fixed == 0 || runtime.is_empty() {
        return fixed.to_string();
    }
    let mut expr = runtime.remove(0);
    for factor in runtime {
        expr = format!("{expr}.saturating_mul({factor})");
    }
    if fixed != 1 {
        expr = format!("{expr}.saturating_mul({fixed})");
    }
    expr
}

fn decode_value(
    ctx: &Ctx<'_>,
    s: &Struct,
    m: &Member,
    dims: &[Dim],
    level: usize,
    sink: &Sink,
    out: &mut Out,
) {
    let (pre, post) = sink.wrap();
    let a = format!("a{level}");
    let n = format!("n{level}");
    let Some((d, rest)) = dims.split_first() else {
        let value = match &m.ty {
            TypeRef::Primitive(p) => format!("r.{}()?", get_fn(*p)),
            TypeRef::Struct(name) => {
                format!(
                    "r.nested(<{} as ::lcm::Message>::decode_body)?",
                    ctx.struct_path(name)
                )
            }
        };
        out.line(&format!("{pre}{value}{post}"));
        return;
    };
    out.open(&format!("{pre}{{"));
    match d.mode {
        DimMode::Const => {
            let len = d.const_len().unwrap_or(0);
            if rest.is_empty() && is_byte(m) {
                out.line(&format!("let mut {a} = [0u8; {len}];"));
                out.line(&format!("{a}.copy_from_slice(r.get_bytes({len})?);"));
            } else {
                out.line(&format!(
                    "let mut {a}: {} = {};",
                    ctx.rust_type(m, dims),
                    ctx.default_expr(dims)
                ));
                out.open(&format!("for e{level} in {a}.iter_mut() {{"));
                decode_value(
                    ctx,
                    s,
                    m,
                    rest,
                    level + 1,
                    &Sink::Assign(format!("e{level}")),
                    out,
                );
                out.close("}");
            }
        }
        DimMode::Var => {
            let dm = s.members.iter().find(|x| x.name == d.size_text);
            let count = match dm {
                Some(dm) => as_i64(dm, &format!("m_{}", dm.name)),
                None => "0".to_owned(),
            };
            let min = elem_min_size(ctx, s, m, rest);
            out.line(&format!("let {n} = r.check_count({count}, {min})?;"));
            if rest.is_empty() && is_byte(m) {
                out.line(&format!("r.get_bytes({n})?.to_vec()"));
                out.close(&format!("}}{post}"));
                return;
            }
            out.line(&format!(
                "let mut {a} = ::std::vec::Vec::with_capacity({n});"
            ));
            out.open(&format!("for _ in 0..{n} {{"));
            decode_value(ctx, s, m, rest, level + 1, &Sink::Push(a.clone()), out);
            out.close("}");
        }
    }
    out.line(&a);
    out.close(&format!("}}{post}"));
}

/// A body-length term: known at generation time or computed from the value.
enum Len {
    Fixed(usize),
    Dyn(String),
}

fn len_of(m: &Member, dims: &[Dim], e: &Expr, level: usize) -> Len {
    if let Some(size) = fixed_elem_size(m, dims) {
        return Len::Fixed(size);
    }
    let Some((d, rest)) = dims.split_first() else {
        return Len::Dyn(match &m.ty {
            TypeRef::Struct(_) => format!("::lcm::Message::body_len({})", e.by_ref()),
            _ => format!("::lcm::Writer::string_len({})", e.by_ref()),
        });
    };
    let var_of_fixed = match d.mode {
        DimMode::Var => fixed_elem_size(m, rest),
        DimMode::Const => None,
    };
    if let Some(size) = var_of_fixed {
        return Len::Dyn(if size == 1 {
            format!("{}.len()", e.text)
        } else {
            format!("{}.len() * {size}", e.text)
        });
    }
    if rest.is_empty() && matches!(m.ty, TypeRef::Struct(_)) {
        return Len::Dyn(format!(
            "{}.iter().map(::lcm::Message::body_len).sum::<usize>()",
            e.text
        ));
    }
    let inner = match len_of(m, rest, &Expr::elem(level), level + 1) {
        Len::Fixed(size) => size.to_string(),
        Len::Dyn(text) => text,
    };
    Len::Dyn(format!(
        "{}.iter().map(|e{level}| {inner}).sum::<usize>()",
        e.text
    ))
}

pub fn body_len(s: &Struct, out: &mut Out) {
    let mut fixed = 0usize;
    let mut terms = Vec::new();
    for m in &s.members {
        let place = Expr::place(format!("self.{}", ident(&m.name)));
        match len_of(m, &m.dims, &place, 0) {
            Len::Fixed(size) => fixed = fixed.saturating_add(size),
            Len::Dyn(text) => terms.push(text),
        }
    }
    if fixed > 0 || terms.is_empty() {
        terms.insert(0, fixed.to_string());
    }
    out.open("fn body_len(&self) -> usize {");
    for (i, t) in terms.iter().enumerate() {
        if i == 0 {
            out.line(t);
        } else {
            out.line(&format!("    + {t}"));
        }
    }
    out.close("}");
}
