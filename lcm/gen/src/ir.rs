//! The parsed form of `.lcm` schemas: what the hasher and the emitters consume.
//!
//! Everything keeps its source location so later passes (cross-file resolution) can still point
//! at the offending token.

use std::fmt;

/// A position in a schema file (1-based line and column, columns counted in characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Loc {
    /// 1-based line.
    pub line: u32,
    /// 1-based column, in characters.
    pub col: u32,
}

/// The nine LCM primitive types.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Primitive {
    /// `int8_t`, Rust `i8`.
    Int8,
    /// `int16_t`, Rust `i16`.
    Int16,
    /// `int32_t`, Rust `i32`.
    Int32,
    /// `int64_t`, Rust `i64`.
    Int64,
    /// `byte`, Rust `u8`.
    Byte,
    /// `boolean`, one byte on the wire, Rust `bool`.
    Boolean,
    /// `float`, Rust `f32`.
    Float,
    /// `double`, Rust `f64`.
    Double,
    /// `string`: i32 length (with the NUL), UTF-8 bytes, NUL; Rust `String`.
    String,
}

impl Primitive {
    /// Every primitive, in the order official lcm-gen lists them.
    pub const ALL: [Primitive; 9] = [
        Primitive::Int8,
        Primitive::Int16,
        Primitive::Int32,
        Primitive::Int64,
        Primitive::Byte,
        Primitive::Float,
        Primitive::Double,
        Primitive::String,
        Primitive::Boolean,
    ];

    /// The schema spelling (`int32_t`), which is also what the base hash mixes in.
    pub fn lcm_name(self) -> &'static str {
        match self {
            Primitive::Int8 => "int8_t",
            Primitive::Int16 => "int16_t",
            Primitive::Int32 => "int32_t",
            Primitive::Int64 => "int64_t",
            Primitive::Byte => "byte",
            Primitive::Boolean => "boolean",
            Primitive::Float => "float",
            Primitive::Double => "double",
            Primitive::String => "string",
        }
    }

    /// The primitive spelled `name` in a schema (`int32_t`), `None` for a struct name.
    pub fn from_lcm_name(name: &str) -> Option<Primitive> {
        Primitive::ALL.into_iter().find(|p| p.lcm_name() == name)
    }

    /// Integer types may size arrays and hold integer consts.
    pub fn is_integer(self) -> bool {
        matches!(
            self,
            Primitive::Int8 | Primitive::Int16 | Primitive::Int32 | Primitive::Int64
        )
    }

    /// Types official lcm-gen accepts for `const` (no byte, boolean or string).
    pub fn is_const_type(self) -> bool {
        self.is_integer() || matches!(self, Primitive::Float | Primitive::Double)
    }

    /// Encoded size; strings report their minimum (empty string: prefix + NUL).
    pub fn min_size(self) -> usize {
        match self {
            Primitive::Int8 | Primitive::Byte | Primitive::Boolean => 1,
            Primitive::Int16 => 2,
            Primitive::Int32 | Primitive::Float => 4,
            Primitive::Int64 | Primitive::Double => 8,
            Primitive::String => 5,
        }
    }
}

impl fmt::Display for Primitive {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.lcm_name())
    }
}

/// A member's element type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TypeRef {
    /// One of the nine primitives.
    Primitive(Primitive),
    /// A struct, by full name (`demo.point_t`, or `plain_t` without a package). A name written
    /// without a dot has already been qualified with the file's package, as lcm-gen does.
    Struct(String),
}

/// Whether an array dimension is fixed or read from an earlier member.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DimMode {
    /// Hashed as 0.
    Const,
    /// Hashed as 1.
    Var,
}

/// One array dimension.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Dim {
    /// Fixed (`[3]`, `[NPTS]`) or sized by a member (`[n]`).
    pub mode: DimMode,
    /// The text the base hash uses: the literal as written (`3`, `0x3`), a const dimension's
    /// value text, or the sizing member's name.
    pub size_text: String,
    /// The const this dimension was written as (`pts[NPTS]`), if any.
    pub const_name: Option<String>,
    /// Where the dimension was written.
    pub loc: Loc,
}

impl Dim {
    /// The element count of a `Const` dimension (validated at parse time to be in 1..=i32::MAX).
    pub fn const_len(&self) -> Option<usize> {
        match self.mode {
            DimMode::Const => {
                crate::literal::parse_int(&self.size_text).and_then(|v| usize::try_from(v).ok())
            }
            DimMode::Var => None,
        }
    }
}

/// A struct member.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    /// The member's name as written (also its Rust field name, escaped if a keyword).
    pub name: String,
    /// Its element type.
    pub ty: TypeRef,
    /// Array dimensions, outermost first; empty for a scalar.
    pub dims: Vec<Dim>,
    /// Comment text that documents the member (leading lines, or a trailing same-line comment).
    pub doc: Option<String>,
    /// Where the member's name was written.
    pub loc: Loc,
    /// Where the type was written (unknown-type errors point here).
    pub type_loc: Loc,
}

/// A const's parsed value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ConstValue {
    /// An integer const's value (range-checked against its type).
    Int(i64),
    /// A `float` or `double` const's value.
    Float(f64),
}

/// `const TYPE NAME = value;`
#[derive(Debug, Clone, PartialEq)]
pub struct Const {
    /// The const's name as written.
    pub name: String,
    /// Its type (an integer, `float` or `double`).
    pub ty: Primitive,
    /// The value as written (a const used as a dimension hashes this text).
    pub value_text: String,
    /// The parsed value.
    pub value: ConstValue,
    /// Comment text that documents the const, as for [`Member::doc`].
    pub doc: Option<String>,
    /// Where the const's name was written.
    pub loc: Loc,
}

/// One `struct` declaration.
#[derive(Debug, Clone, PartialEq)]
pub struct Struct {
    /// Dotted package (`a.b`), empty for none.
    pub package: String,
    /// The struct's name without the package.
    pub name: String,
    /// Members in declaration order (the wire order).
    pub members: Vec<Member>,
    /// Consts in declaration order (not on the wire, not hashed).
    pub consts: Vec<Const>,
    /// Comment text in front of `struct`, if any.
    pub doc: Option<String>,
    /// The schema file, as the caller named it.
    pub file: String,
    /// Where the struct's name was written.
    pub loc: Loc,
}

impl Struct {
    /// `package.name`, or `name` without a package.
    pub fn full_name(&self) -> String {
        if self.package.is_empty() {
            self.name.clone()
        } else {
            format!("{}.{}", self.package, self.name)
        }
    }
}

/// One parsed schema file.
#[derive(Debug, Clone, PartialEq)]
pub struct Schema {
    /// The file, as the caller named it.
    pub file: String,
    /// Its structs, in declaration order, each already qualified with the file's package.
    pub structs: Vec<Struct>,
}
