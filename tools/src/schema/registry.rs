//! The set of types the decoder knows, compiled once from schema text into a layout the decoder
//! walks without string lookups, and indexed by the full recursive fingerprint (what a message's
//! first 8 bytes hold).

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use lcm_gen::SchemaError;
use lcm_gen::ir::{DimMode, Primitive, Schema, TypeRef};

use super::embedded::HSC_SCHEMAS;
use super::plan::Compiled;
use super::text::push_json_str;

/// Why a registry could not be built: a schema file or folder could not be read
/// ([`lcm_gen::Error::Io`]), or a schema is wrong ([`lcm_gen::Error::Schema`]).
pub type RegistryError = lcm_gen::Error;

/// An element type after resolution: a primitive, or a struct by registry index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Elem {
    Prim(Primitive),
    Struct(usize),
}

/// One array dimension: a fixed count, or the value of an earlier member (by member index).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DimLayout {
    Fixed(usize),
    Member(usize),
}

#[derive(Debug, Clone)]
pub(crate) struct MemberLayout {
    pub(crate) name: Arc<str>,
    pub(crate) elem: Elem,
    pub(crate) dims: Vec<DimLayout>,
    /// Where the walk keeps this member's value when a later dimension reads it.
    pub(crate) slot: Option<usize>,
    /// `"name":` as JSON writes it.
    pub(crate) json_key: Box<[u8]>,
}

/// One known type.
#[derive(Debug, Clone)]
pub struct TypeInfo {
    /// `package.name`.
    pub name: Arc<str>,
    /// The full recursive fingerprint (spec 4.2).
    pub fingerprint: u64,
    /// Fewest bytes a body takes; bounds array counts by the remaining input.
    pub min_body_size: usize,
    /// The schema file it came from, as named when loading.
    pub file: String,
    pub(crate) members: Vec<MemberLayout>,
    /// Members that size a later dimension (each has a `slot`).
    pub(crate) dim_slots: usize,
    /// No variable dimension anywhere inside (nested types included): every message of the type
    /// has the same scalars in the same order, so its CSV columns follow from one message.
    pub(crate) fixed_shape: bool,
    /// Fixed shape and no string anywhere inside: every message's body is the same size.
    pub(crate) fixed_size: bool,
}

impl TypeInfo {
    /// The name of member `index` (in schema order).
    pub fn member_name(&self, index: usize) -> &str {
        self.members.get(index).map_or("", |m| &m.name)
    }

    /// Whether every message of this type has the same scalars in the same order (no variable
    /// dimension anywhere inside it).
    pub fn is_fixed_shape(&self) -> bool {
        self.fixed_shape
    }

    /// Fixed shape and no strings: every message of the type reads the same bytes.
    pub fn is_fixed_size(&self) -> bool {
        self.fixed_size
    }
}

/// Types by fingerprint and by name.
#[derive(Debug, Clone, Default)]
pub struct Registry {
    pub(crate) types: Vec<TypeInfo>,
    by_fingerprint: HashMap<u64, usize>,
    by_name: HashMap<String, usize>,
    /// Pairs of type names that share a fingerprint (the hash ignores names, so two structs with
    /// identical members collide); the first loaded wins the fingerprint.
    collisions: Vec<(Arc<str>, Arc<str>)>,
    /// By type index: layouts and decode plans ([`super::plan`]).
    pub(crate) compiled: Vec<Compiled>,
}

impl Registry {
    /// The `hsc` schemas compiled into this binary.
    pub fn hsc() -> Result<Self, RegistryError> {
        Self::from_sources(&[], HSC_SCHEMAS.iter().copied())
    }

    /// The `hsc` schemas plus every `*.lcm` under `dir` (recursively, in path order). A user type
    /// with the same full name as an embedded one replaces it (the user may hold a newer
    /// revision).
    pub fn hsc_with_dir(dir: &Path) -> Result<Self, RegistryError> {
        let files = lcm_gen::schemas_below(dir)?;
        let mut user = Vec::with_capacity(files.len());
        for path in &files {
            let text = std::fs::read_to_string(path).map_err(|source| RegistryError::Io {
                path: path.clone(),
                source,
            })?;
            user.push(lcm_gen::parse(&path.display().to_string(), &text)?);
        }
        Self::from_sources(&user, HSC_SCHEMAS.iter().copied())
    }

    /// Builds a registry from already-parsed user schemas and `(file, text)` base schemas; base
    /// files declaring a type the user schemas also declare are left out.
    pub fn from_sources<'a>(
        user: &[Schema],
        base: impl IntoIterator<Item = (&'a str, &'a str)>,
    ) -> Result<Self, RegistryError> {
        let user_names: Vec<String> = user
            .iter()
            .flat_map(|s| s.structs.iter().map(|t| t.full_name()))
            .collect();
        let mut all: Vec<Schema> = user.to_vec();
        for (file, text) in base {
            let schema = lcm_gen::parse(file, text)?;
            let shadowed = schema
                .structs
                .iter()
                .any(|t| user_names.contains(&t.full_name()));
            if !shadowed {
                all.push(schema);
            }
        }
        Self::from_schemas(&all)
    }

    /// Resolves `schemas` together and compiles every struct.
    pub fn from_schemas(schemas: &[Schema]) -> Result<Self, RegistryError> {
        let set = lcm_gen::resolve(schemas)?;
        let index: HashMap<String, usize> = set
            .structs()
            .iter()
            .enumerate()
            .map(|(i, s)| (s.full_name(), i))
            .collect();
        let mut reg = Registry::default();
        for s in set.structs() {
            let full = s.full_name();
            let mut members = Vec::with_capacity(s.members.len());
            for m in &s.members {
                let elem = match &m.ty {
                    TypeRef::Primitive(p) => Elem::Prim(*p),
                    // resolve() checked every reference names a declared type.
                    TypeRef::Struct(t) => match index.get(t) {
                        Some(&j) => Elem::Struct(j),
                        None => {
                            return Err(SchemaError::new(
                                &s.file,
                                m.type_loc,
                                format!("unknown type '{t}'"),
                            )
                            .into());
                        }
                    },
                };
                let mut dims = Vec::with_capacity(m.dims.len());
                for d in &m.dims {
                    let dim = match d.mode {
                        DimMode::Const => d.const_len().map(DimLayout::Fixed),
                        DimMode::Var => s
                            .members
                            .iter()
                            .position(|o| o.name == d.size_text)
                            .map(DimLayout::Member),
                    };
                    let Some(dim) = dim else {
                        return Err(SchemaError::new(
                            &s.file,
                            d.loc,
                            format!("cannot size dimension '{}'", d.size_text),
                        )
                        .into());
                    };
                    dims.push(dim);
                }
                let mut json_key = Vec::with_capacity(m.name.len() + 3);
                push_json_str(&mut json_key, &m.name);
                json_key.push(b':');
                members.push(MemberLayout {
                    name: Arc::from(m.name.as_str()),
                    elem,
                    dims,
                    slot: None,
                    json_key: json_key.into(),
                });
            }
            let mut dim_slots = 0;
            for i in 0..members.len() {
                let sizes_a_dim = members
                    .iter()
                    .any(|m| m.dims.contains(&DimLayout::Member(i)));
                if sizes_a_dim {
                    members[i].slot = Some(dim_slots);
                    dim_slots += 1;
                }
            }
            let info = TypeInfo {
                name: Arc::from(full.as_str()),
                fingerprint: set.fingerprint(&full).unwrap_or_default(),
                min_body_size: set.min_body_size(&full).unwrap_or_default(),
                file: s.file.clone(),
                members,
                dim_slots,
                fixed_shape: false,
                fixed_size: false,
            };
            let i = reg.types.len();
            match reg.by_fingerprint.get(&info.fingerprint) {
                Some(&first) => reg
                    .collisions
                    .push((reg.types[first].name.clone(), info.name.clone())),
                None => {
                    reg.by_fingerprint.insert(info.fingerprint, i);
                }
            }
            reg.by_name.insert(full, i);
            reg.types.push(info);
        }
        // A string has one column whatever its length, so it keeps the shape fixed, not the size.
        let any_prim: fn(Primitive) -> bool = |_| true;
        let no_string: fn(Primitive) -> bool = |p| p != Primitive::String;
        let mut shape_state = vec![Fixed::Unknown; reg.types.len()];
        let mut size_state = vec![Fixed::Unknown; reg.types.len()];
        for i in 0..reg.types.len() {
            reg.types[i].fixed_shape = fixed(&reg.types, i, any_prim, &mut shape_state);
            reg.types[i].fixed_size = fixed(&reg.types, i, no_string, &mut size_state);
        }
        reg.compile_plans();
        Ok(reg)
    }

    /// Every type, in load order.
    pub fn types(&self) -> impl Iterator<Item = &TypeInfo> {
        self.types.iter()
    }

    /// The type with this LCM fingerprint.
    pub fn by_fingerprint(&self, fingerprint: u64) -> Option<&TypeInfo> {
        self.by_fingerprint
            .get(&fingerprint)
            .map(|&i| &self.types[i])
    }

    /// The type called `package.name`.
    pub fn by_name(&self, full_name: &str) -> Option<&TypeInfo> {
        self.by_name.get(full_name).map(|&i| &self.types[i])
    }

    /// Type names sharing a fingerprint with an earlier type (which wins it).
    pub fn collisions(&self) -> &[(Arc<str>, Arc<str>)] {
        &self.collisions
    }

    pub(crate) fn index_of_fingerprint(&self, fingerprint: u64) -> Option<usize> {
        self.by_fingerprint.get(&fingerprint).copied()
    }

    pub(crate) fn index_of_name(&self, full_name: &str) -> Option<usize> {
        self.by_name.get(full_name).copied()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fixed {
    Unknown,
    Visiting,
    Yes,
    No,
}

/// Whether type `i` has no variable dimension anywhere inside and every primitive in it passes
/// `prim_ok`; a type that contains itself (through a variable array, the only way it can) is
/// not fixed. Fixed shape: any primitive; fixed size: no strings.
fn fixed(
    types: &[TypeInfo],
    i: usize,
    prim_ok: fn(Primitive) -> bool,
    state: &mut [Fixed],
) -> bool {
    match state[i] {
        Fixed::Yes => return true,
        Fixed::No | Fixed::Visiting => return false,
        Fixed::Unknown => {}
    }
    state[i] = Fixed::Visiting;
    let fixed_here = types[i].members.iter().all(|m| {
        m.dims.iter().all(|d| matches!(d, DimLayout::Fixed(_)))
            && match m.elem {
                Elem::Prim(p) => prim_ok(p),
                Elem::Struct(j) => fixed(types, j, prim_ok, state),
            }
    });
    state[i] = if fixed_here { Fixed::Yes } else { Fixed::No };
    fixed_here
}
