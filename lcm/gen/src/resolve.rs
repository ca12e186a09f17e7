//! Joins parsed files into one [`TypeSet`]: every struct reference must name a declared type,
//! no type is declared twice, no struct contains itself by value (that would be infinitely
//! large), and every type's fingerprint and minimum encoded size are computed.

use std::collections::HashMap;

use crate::error::SchemaError;
use crate::hash;
use crate::ir::{DimMode, Member, Schema, Struct, TypeRef};

/// Largest minimum body size accepted: LCM lengths are i32 (log files, the C API).
const MAX_MIN_BODY_SIZE: u64 = i32::MAX as u64;

/// A resolved set of types, in file then declaration order.
#[derive(Debug, Clone)]
pub struct TypeSet {
    files: Vec<String>,
    structs: Vec<Struct>,
    index: HashMap<String, usize>,
    base_hashes: Vec<u64>,
    fingerprints: Vec<u64>,
    min_body_sizes: Vec<usize>,
}

impl TypeSet {
    /// The schema files, as the caller named them, in the order given.
    pub fn files(&self) -> &[String] {
        &self.files
    }
    /// All structs, in file then declaration order.
    pub fn structs(&self) -> &[Struct] {
        &self.structs
    }
    /// The struct named `full_name` (`package.name`), if the set has it.
    pub fn get(&self, full_name: &str) -> Option<&Struct> {
        self.index.get(full_name).map(|&i| &self.structs[i])
    }
    /// The base hash of spec 4.1 (what `lcm-gen -d` prints).
    pub fn base_hash(&self, full_name: &str) -> Option<u64> {
        self.index.get(full_name).map(|&i| self.base_hashes[i])
    }
    /// The full recursive fingerprint of spec 4.2 (what goes on the wire).
    pub fn fingerprint(&self, full_name: &str) -> Option<u64> {
        self.index.get(full_name).map(|&i| self.fingerprints[i])
    }
    /// Fewest bytes a body of this type can take (variable arrays empty, strings empty).
    pub fn min_body_size(&self, full_name: &str) -> Option<usize> {
        self.index.get(full_name).map(|&i| self.min_body_sizes[i])
    }
}

/// Hint for type names people reach for from other languages.
fn type_hint(name: &str) -> &'static str {
    let short = name.rsplit('.').next().unwrap_or(name);
    match short {
        "int" | "long" | "short" | "char" | "unsigned" | "uint8_t" | "uint16_t" | "uint32_t"
        | "uint64_t" | "int8" | "int16" | "int32" | "int64" | "i8" | "i16" | "i32" | "i64" => {
            " (LCM integer types are int8_t, int16_t, int32_t and int64_t; there are no unsigned types)"
        }
        "bool" => " (the LCM boolean type is 'boolean')",
        "float32" | "float64" | "f32" | "f64" | "real" => {
            " (LCM floating types are 'float' and 'double')"
        }
        "uint8" | "u8" | "octet" => " (the LCM byte type is 'byte')",
        "str" | "String" | "char*" => " (the LCM string type is 'string')",
        _ => "",
    }
}

/// Resolves `schemas` (each parsed on its own) into one set.
pub fn resolve(schemas: &[Schema]) -> Result<TypeSet, SchemaError> {
    let structs: Vec<Struct> = schemas
        .iter()
        .flat_map(|s| s.structs.iter().cloned())
        .collect();
    let mut index = HashMap::new();
    for (i, s) in structs.iter().enumerate() {
        let name = s.full_name();
        if let Some(&first) = index.get(&name) {
            let f: &Struct = &structs[first];
            return Err(SchemaError::new(
                &s.file,
                s.loc,
                format!(
                    "duplicate type '{name}' (first declared at {}:{}:{})",
                    f.file, f.loc.line, f.loc.col
                ),
            ));
        }
        index.insert(name, i);
    }

    // member_types[i]: the struct index of each struct-typed member of struct i, in order.
    let mut member_types = Vec::with_capacity(structs.len());
    for s in &structs {
        let mut refs = Vec::new();
        for m in &s.members {
            if let TypeRef::Struct(target) = &m.ty {
                let Some(&j) = index.get(target) else {
                    return Err(SchemaError::new(
                        &s.file,
                        m.type_loc,
                        format!(
                            "unknown type '{target}' for member '{}' (not declared in any of the \
                             given schema files){}",
                            m.name,
                            type_hint(target)
                        ),
                    ));
                };
                refs.push(j);
            }
        }
        member_types.push(refs);
    }

    let min_body_sizes = min_sizes(&structs, &index)?;
    let base_hashes: Vec<u64> = structs.iter().map(hash::base_hash).collect();
    let fingerprints = hash::fingerprints(&base_hashes, &member_types);
    Ok(TypeSet {
        files: schemas.iter().map(|s| s.file.clone()).collect(),
        structs,
        index,
        base_hashes,
        fingerprints,
        min_body_sizes,
    })
}

/// A member is stored by value (not behind a `Vec`) when all its dimensions are fixed.
fn by_value(m: &Member) -> bool {
    m.dims.iter().all(|d| d.mode == DimMode::Const)
}

/// Minimum body sizes, rejecting by-value containment cycles and absurdly large types.
fn min_sizes(
    structs: &[Struct],
    index: &HashMap<String, usize>,
) -> Result<Vec<usize>, SchemaError> {
    #[derive(Clone, Copy, PartialEq)]
    enum State {
        New,
        Active,
        Done(u64),
    }
    let mut state = vec![State::New; structs.len()];
    for root in 0..structs.len() {
        // Iterative DFS: (struct, next member index, size so far).
        let mut stack: Vec<(usize, usize, u64)> = Vec::new();
        if state[root] == State::New {
            state[root] = State::Active;
            stack.push((root, 0, 0));
        }
        while let Some(&(i, next, acc)) = stack.last() {
            let s = &structs[i];
            let Some(m) = s.members.get(next) else {
                state[i] = State::Done(acc);
                stack.pop();
                continue;
            };
            let elem = match &m.ty {
                _ if !by_value(m) => Some(0),
                TypeRef::Primitive(p) => Some(p.min_size() as u64),
                TypeRef::Struct(name) => {
                    let j = index.get(name).copied().unwrap_or(i);
                    match state[j] {
                        State::Done(size) => Some(size),
                        State::Active => {
                            let cycle: Vec<String> = stack
                                .iter()
                                .skip_while(|(k, _, _)| *k != j)
                                .map(|(k, _, _)| structs[*k].full_name())
                                .chain([structs[j].full_name()])
                                .collect();
                            return Err(SchemaError::new(
                                &s.file,
                                m.loc,
                                format!(
                                    "member '{}' makes '{}' contain itself ({}): that is infinitely \
                                     large; a struct can only contain itself through a \
                                     variable-length array",
                                    m.name,
                                    s.full_name(),
                                    cycle.join(" -> ")
                                ),
                            ));
                        }
                        State::New => {
                            state[j] = State::Active;
                            stack.push((j, 0, 0));
                            None
                        }
                    }
                }
            };
            let Some(elem) = elem else { continue };
            let count = if by_value(m) {
                m.dims.iter().try_fold(1u64, |n, d| {
                    n.checked_mul(d.const_len().unwrap_or(0) as u64)
                })
            } else {
                Some(0)
            };
            let total = count
                .and_then(|c| c.checked_mul(elem))
                .and_then(|t| t.checked_add(acc))
                .filter(|&t| t <= MAX_MIN_BODY_SIZE);
            let Some(total) = total else {
                return Err(SchemaError::new(
                    &s.file,
                    m.loc,
                    format!(
                        "member '{}' makes '{}' larger than {MAX_MIN_BODY_SIZE} bytes, more than \
                         any LCM message can hold",
                        m.name,
                        s.full_name()
                    ),
                ));
            };
            if let Some(top) = stack.last_mut() {
                top.1 += 1;
                top.2 = total;
            }
        }
    }
    Ok(state
        .into_iter()
        .map(|s| match s {
            State::Done(size) => size as usize,
            _ => 0,
        })
        .collect())
}
