//! The Rust emitter: one source string for a whole [`TypeSet`], meant to be `include!`d.
//!
//! Layout: one `pub mod` per package component, package-less types at the top level, every
//! path between generated items relative (`super::…`), so the text works wherever it is
//! included. Names stay as the schema spells them (`point_t`), keywords become raw identifiers.

mod codec;
pub mod names;
mod out;
mod serde_array;

use std::collections::{BTreeMap, BTreeSet};

use crate::error::SchemaError;
use crate::ir::{ConstValue, Dim, DimMode, Member, Primitive, Struct, TypeRef};
use crate::resolve::TypeSet;
use names::{HELPER_MODULE, check_ident, check_type_name, components, ident, type_path};
use out::Out;

/// serde and `Default` stop at arrays of 32.
const STD_ARRAY_MAX: usize = 32;

/// What the emitter needs while writing items of one package module.
pub(crate) struct Ctx<'a> {
    set: &'a TypeSet,
    /// Components of the module being written.
    module: Vec<&'a str>,
}

impl Ctx<'_> {
    fn struct_path(&self, full_name: &str) -> String {
        let (pkg, name) = full_name.rsplit_once('.').unwrap_or(("", full_name));
        type_path(&self.module, &components(pkg), name)
    }

    fn min_size(&self, full_name: &str) -> usize {
        self.set.min_body_size(full_name).unwrap_or(0)
    }

    fn elem_type(&self, ty: &TypeRef) -> String {
        match ty {
            TypeRef::Primitive(p) => match p {
                Primitive::Int8 => "i8",
                Primitive::Int16 => "i16",
                Primitive::Int32 => "i32",
                Primitive::Int64 => "i64",
                Primitive::Byte => "u8",
                Primitive::Boolean => "bool",
                Primitive::Float => "f32",
                Primitive::Double => "f64",
                Primitive::String => "::std::string::String",
            }
            .to_owned(),
            TypeRef::Struct(name) => self.struct_path(name),
        }
    }

    /// The Rust type of `m` below the leading dimensions already peeled off (`dims` is a
    /// suffix of `m.dims`).
    fn rust_type(&self, m: &Member, dims: &[Dim]) -> String {
        dims.iter()
            .rev()
            .fold(self.elem_type(&m.ty), |inner, d| match d.mode {
                DimMode::Const => format!("[{inner}; {}]", d.const_len().unwrap_or(0)),
                DimMode::Var => format!("::std::vec::Vec<{inner}>"),
            })
    }

    /// A default value for a type with these dimensions, working past 32-element arrays.
    fn default_expr(&self, dims: &[Dim]) -> String {
        match dims.split_first() {
            Some((d, rest)) if d.mode == DimMode::Const && has_big_array(dims) => {
                format!("::core::array::from_fn(|_| {})", self.default_expr(rest))
            }
            _ => "::core::default::Default::default()".to_owned(),
        }
    }
}

/// A member as a schema declares it: `int32_t n`, `demo.point_t pts[n][3]`.
fn member_decl(m: &Member) -> String {
    let ty = match &m.ty {
        TypeRef::Primitive(p) => p.lcm_name().to_owned(),
        TypeRef::Struct(name) => name.clone(),
    };
    let dims: String = m
        .dims
        .iter()
        .map(|d| format!("[{}]", d.const_name.as_deref().unwrap_or(&d.size_text)))
        .collect();
    format!("{ty} {}{dims}", m.name)
}

fn has_big_array(dims: &[Dim]) -> bool {
    dims.iter()
        .any(|d| d.const_len().is_some_and(|n| n > STD_ARRAY_MAX))
}

fn needs_manual_default(s: &Struct) -> bool {
    s.members.iter().any(|m| has_big_array(&m.dims))
}

/// Rejects what Rust cannot express: names it cannot spell, a type and a package module of
/// the same name, the reserved helper module name.
fn check_rust_names(set: &TypeSet) -> Result<(), SchemaError> {
    let mut modules = BTreeSet::new();
    for s in set.structs() {
        let comps = components(&s.package);
        for (i, c) in comps.iter().enumerate() {
            check_ident(&s.file, s.loc, "package component", c)?;
            modules.insert(comps[..=i].join("."));
        }
        check_type_name(&s.file, s.loc, &s.name)?;
        for m in &s.members {
            check_ident(&s.file, m.loc, "member name", &m.name)?;
        }
        for c in &s.consts {
            check_ident(&s.file, c.loc, "const name", &c.name)?;
        }
        let root_name = comps.first().copied().unwrap_or(&s.name);
        if root_name == HELPER_MODULE {
            return Err(SchemaError::new(
                &s.file,
                s.loc,
                format!("'{HELPER_MODULE}' is reserved for the generated code; rename it"),
            ));
        }
    }
    for s in set.structs() {
        let full = s.full_name();
        if modules.contains(&full) {
            return Err(SchemaError::new(
                &s.file,
                s.loc,
                format!(
                    "type '{full}' has the same name as package '{full}': Rust cannot have a \
                     struct and a module of one name side by side"
                ),
            ));
        }
    }
    Ok(())
}

#[derive(Default)]
struct Node<'a> {
    structs: Vec<&'a Struct>,
    children: BTreeMap<&'a str, Node<'a>>,
}

/// Generates the Rust for every type in `set`. Fails only on names Rust cannot express.
pub fn generate_rust(set: &TypeSet) -> Result<String, SchemaError> {
    check_rust_names(set)?;
    let mut root = Node::default();
    for s in set.structs() {
        let mut node = &mut root;
        for c in components(&s.package) {
            node = node.children.entry(c).or_default();
        }
        node.structs.push(s);
    }
    let mut out = Out::default();
    let files = if set.files().is_empty() {
        "no schemas".to_owned()
    } else {
        set.files().join(", ")
    };
    out.line(&format!(
        "// @generated by lcm-gen (hsc-rig) from {files}. Do not edit."
    ));
    emit_node(set, &root, &mut Vec::new(), &mut out);
    let helper_needed = set
        .structs()
        .iter()
        .any(|s| s.members.iter().any(|m| has_big_array(&m.dims)));
    if helper_needed {
        let ctx = Ctx {
            set,
            module: vec![HELPER_MODULE],
        };
        let impls: String = set
            .structs()
            .iter()
            .map(|s| serde_array::struct_impl(&ctx.struct_path(&s.full_name())))
            .collect();
        out.line("");
        let text = serde_array::MODULE.replace("{struct_impls}", &impls);
        for l in text.lines() {
            out.line(l);
        }
    }
    Ok(out.into_string())
}

fn emit_node<'a>(set: &TypeSet, node: &Node<'a>, path: &mut Vec<&'a str>, out: &mut Out) {
    let ctx = Ctx {
        set,
        module: path.clone(),
    };
    // A blank line between items, but none right after a module's opening brace.
    let mut first = !path.is_empty();
    let mut separate = |out: &mut Out| {
        if !first {
            out.line("");
        }
        first = false;
    };
    for s in &node.structs {
        separate(out);
        emit_struct(&ctx, s, out);
    }
    for (name, child) in &node.children {
        separate(out);
        path.push(name);
        // Every generated public item has a doc comment (crates that include the text may
        // run `missing_docs`); a package has no comment of its own in a schema.
        out.line(&format!("/// LCM package `{}`.", path.join(".")));
        // The includer may well wrap the text in a module named like the package.
        if name.chars().any(|c| c.is_ascii_uppercase()) {
            out.line("#[allow(non_snake_case, clippy::module_inception)]");
        } else {
            out.line("#[allow(clippy::module_inception)]");
        }
        out.open(&format!("pub mod {} {{", ident(name)));
        emit_node(set, child, path, out);
        path.pop();
        out.close("}");
    }
}

fn emit_struct(ctx: &Ctx<'_>, s: &Struct, out: &mut Out) {
    let name = ident(&s.name);
    let full = s.full_name();
    if out.doc(s.doc.as_deref()) {
        out.line("///");
    }
    let fp = ctx.set.fingerprint(&full).unwrap_or(0);
    out.line(&format!(
        "/// LCM type `{full}` (fingerprint `0x{fp:016x}`), from `{}`.",
        s.file
    ));
    out.line("#[allow(non_camel_case_types, non_snake_case)]");
    let manual_default = needs_manual_default(s);
    let default = if manual_default { "" } else { "Default, " };
    out.line(&format!(
        "#[derive(Debug, Clone, PartialEq, {default}::serde::Serialize, ::serde::Deserialize)]"
    ));
    if s.members.is_empty() {
        out.line(&format!("pub struct {name} {{}}"));
    } else {
        out.open(&format!("pub struct {name} {{"));
        for m in &s.members {
            if !out.doc(m.doc.as_deref()) {
                // No comment in the schema: the declaration at least gives the LCM type and
                // what sizes each dimension.
                out.line(&format!("/// Schema member `{}`.", member_decl(m)));
            }
            if has_big_array(&m.dims) {
                let helper = format!("{}{HELPER_MODULE}", "super::".repeat(ctx.module.len()));
                out.line(&format!("#[serde(with = \"{helper}\")]"));
            }
            out.line(&format!(
                "pub {}: {},",
                ident(&m.name),
                ctx.rust_type(m, &m.dims)
            ));
        }
        out.close("}");
    }

    if manual_default {
        out.line("");
        out.open(&format!("impl ::core::default::Default for {name} {{"));
        out.open("fn default() -> Self {");
        out.open("Self {");
        for m in &s.members {
            out.line(&format!(
                "{}: {},",
                ident(&m.name),
                ctx.default_expr(&m.dims)
            ));
        }
        out.close("}");
        out.close("}");
        out.close("}");
    }

    if !s.consts.is_empty() {
        out.line("");
        // A schema's value is its own: `const double PI=3.1415926;` (official lcmtest) is not
        // an approximation this code chose.
        out.line("#[allow(non_upper_case_globals, clippy::approx_constant)]");
        out.open(&format!("impl {name} {{"));
        for c in &s.consts {
            if !out.doc(c.doc.as_deref()) {
                out.line(&format!(
                    "/// Schema const `const {} {} = {}`.",
                    c.ty.lcm_name(),
                    c.name,
                    c.value_text
                ));
            }
            let value = match (c.value, c.ty) {
                (ConstValue::Int(v), _) => v.to_string(),
                (ConstValue::Float(v), Primitive::Float) => format!("{:?}", v as f32),
                (ConstValue::Float(v), _) => format!("{v:?}"),
            };
            let ty = ctx.elem_type(&TypeRef::Primitive(c.ty));
            out.line(&format!("pub const {}: {ty} = {value};", ident(&c.name)));
        }
        out.close("}");
    }

    out.line("");
    out.line("#[allow(non_snake_case)]");
    out.open(&format!("impl ::lcm::Message for {name} {{"));
    out.line(&format!("const TYPE_NAME: &'static str = \"{full}\";"));
    out.line(&format!("const FINGERPRINT: u64 = 0x{fp:016x};"));
    out.line(&format!(
        "const MIN_BODY_SIZE: usize = {};",
        ctx.min_size(&full)
    ));
    out.line("");
    codec::encode_body(s, out);
    out.line("");
    codec::decode_body(ctx, s, out);
    out.line("");
    codec::body_len(s, out);
    out.close("}");
}
