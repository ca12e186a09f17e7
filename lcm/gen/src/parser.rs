//! Recursive-descent parser for one `.lcm` file, with lcm-gen's per-struct semantic checks
//! (duplicate names, what may size an array, const types and ranges).
//!
//! Cross-file questions (does `demo.point_t` exist? does a struct contain itself?) are left to
//! [`mod@crate::resolve`]. The `package` directive applies to the structs after it in the same file
//! only; nothing carries over to the next file.

use crate::error::SchemaError;
use crate::ir::{Const, ConstValue, Dim, DimMode, Loc, Member, Primitive, Schema, Struct, TypeRef};
use crate::lexer::{Tok, Token, tokenize};
use crate::literal::{IntError, check_int, parse_float};

/// Array dimensions per member. Official lcm-gen has no limit; this keeps the emitter's
/// per-dimension recursion (and the generated types) sane for any input.
pub const MAX_DIMS: usize = 32;

const ENUMS_UNSUPPORTED: &str = "enums are not supported (legacy LCM enums are deprecated): use an \
     integer member and consts instead";

/// A significant token with the comments around it.
#[derive(Debug)]
struct Sig {
    tok: Tok,
    loc: Loc,
    /// Own-line comments right before this token.
    doc: Option<String>,
    /// A comment after this token on the same line.
    trailing: Option<String>,
}

/// Parses one schema file. `file` is only used to label errors and the IR.
pub fn parse(file: &str, src: &str) -> Result<Schema, SchemaError> {
    let mut p = Parser {
        file,
        toks: attach_comments(tokenize(file, src)?),
        pos: 0,
        package: String::new(),
    };
    let mut structs = Vec::new();
    loop {
        let t = p.peek();
        match &t.tok {
            Tok::Eof => break,
            Tok::Ident(kw) if kw == "package" => p.parse_package()?,
            Tok::Ident(kw) if kw == "struct" => structs.push(p.parse_struct()?),
            Tok::Ident(kw) if kw == "enum" => return Err(p.err_at(t.loc, ENUMS_UNSUPPORTED)),
            other => {
                return Err(p.err_at(
                    t.loc,
                    format!("expected 'struct' or 'package', found {other}"),
                ));
            }
        }
    }
    Ok(Schema {
        file: file.to_owned(),
        structs,
    })
}

/// A trailing same-line comment goes after the leading ones (a leading comment is often a
/// group heading, the trailing one is about this item).
fn append_doc(doc: &mut Option<String>, trailing: &str) {
    *doc = Some(match doc.take() {
        Some(lead) => format!("{lead}\n\n{trailing}"),
        None => trailing.to_owned(),
    });
}

fn attach_comments(tokens: Vec<Token>) -> Vec<Sig> {
    let mut out: Vec<Sig> = Vec::new();
    let mut pending: Vec<String> = Vec::new();
    for t in tokens {
        match t.tok {
            Tok::Comment { text, own_line } => match out.last_mut() {
                Some(prev) if !own_line => {
                    prev.trailing = Some(match prev.trailing.take() {
                        Some(before) => format!("{before}\n{text}"),
                        None => text,
                    });
                }
                _ => pending.push(text),
            },
            tok => {
                let doc = (!pending.is_empty()).then(|| pending.join("\n"));
                pending.clear();
                out.push(Sig {
                    tok,
                    loc: t.loc,
                    doc,
                    trailing: None,
                });
            }
        }
    }
    out
}

struct Parser<'a> {
    file: &'a str,
    /// Always ends with `Tok::Eof`.
    toks: Vec<Sig>,
    pos: usize,
    package: String,
}

/// Where a name was declared inside the struct being parsed.
enum Declared<'s> {
    Member(&'s Member),
    Const(&'s Const),
}

impl Parser<'_> {
    fn peek(&self) -> &Sig {
        // `toks` ends with Eof and `bump` never moves past it.
        let last = self.toks.len().saturating_sub(1);
        &self.toks[self.pos.min(last)]
    }

    fn bump(&mut self) -> &Sig {
        let at = self.pos.min(self.toks.len().saturating_sub(1));
        if self.pos + 1 < self.toks.len() {
            self.pos += 1;
        }
        &self.toks[at]
    }

    fn err_at(&self, loc: Loc, msg: impl Into<String>) -> SchemaError {
        SchemaError::new(self.file, loc, msg)
    }

    fn is_punct(&self, c: char) -> bool {
        self.peek().tok == Tok::Punct(c)
    }

    /// Consumes `c` or fails with "expected 'c' {context}, found ...".
    fn expect_punct(&mut self, c: char, context: &str) -> Result<&Sig, SchemaError> {
        if self.is_punct(c) {
            return Ok(self.bump());
        }
        let t = self.peek();
        Err(self.err_at(t.loc, format!("expected '{c}' {context}, found {}", t.tok)))
    }

    /// Consumes an identifier or fails with "expected {what}, found ...".
    fn expect_ident(&mut self, what: &str) -> Result<(String, Loc), SchemaError> {
        let t = self.peek();
        if let Tok::Ident(name) = &t.tok {
            let out = (name.clone(), t.loc);
            self.bump();
            return Ok(out);
        }
        Err(self.err_at(t.loc, format!("expected {what}, found {}", t.tok)))
    }

    /// An identifier without dots (struct, member and const names).
    fn expect_plain_ident(&mut self, what: &str) -> Result<(String, Loc), SchemaError> {
        let (name, loc) = self.expect_ident(what)?;
        if name.contains('.') {
            return Err(self.err_at(
                loc,
                format!("expected {what}, found '{name}' (names cannot contain '.')"),
            ));
        }
        Ok((name, loc))
    }

    fn parse_package(&mut self) -> Result<(), SchemaError> {
        self.bump();
        let (name, _) = self.expect_ident("a package name after 'package'")?;
        self.expect_punct(';', "after package name")?;
        self.package = name;
        Ok(())
    }

    fn parse_struct(&mut self) -> Result<Struct, SchemaError> {
        let kw = self.bump();
        let (loc, doc) = (kw.loc, kw.doc.clone());
        let (name, _) = self.expect_plain_ident("a struct name after 'struct'")?;
        self.expect_punct('{', "after struct name")?;
        let mut s = Struct {
            package: self.package.clone(),
            name,
            members: Vec::new(),
            consts: Vec::new(),
            doc,
            file: self.file.to_owned(),
            loc,
        };
        loop {
            let t = self.peek();
            match &t.tok {
                Tok::Punct('}') => {
                    self.bump();
                    return Ok(s);
                }
                Tok::Ident(kw) if kw == "const" => self.parse_const(&mut s)?,
                Tok::Ident(kw) if kw == "enum" => return Err(self.err_at(t.loc, ENUMS_UNSUPPORTED)),
                Tok::Ident(kw) if kw == "struct" => {
                    return Err(self.err_at(
                        t.loc,
                        "nested struct declarations are not supported: declare the struct at top \
                         level and use it as a member type",
                    ));
                }
                Tok::Ident(_) => self.parse_member(&mut s)?,
                Tok::Eof => {
                    return Err(self.err_at(
                        t.loc,
                        format!(
                            "expected '}}' to close struct '{}' (opened at line {}), found end of file",
                            s.name, s.loc.line
                        ),
                    ));
                }
                other => {
                    return Err(self.err_at(
                        t.loc,
                        format!("expected a member type, 'const' or '}}', found {other}"),
                    ));
                }
            }
        }
    }

    fn declared<'s>(s: &'s Struct, name: &str) -> Option<Declared<'s>> {
        if let Some(m) = s.members.iter().find(|m| m.name == name) {
            return Some(Declared::Member(m));
        }
        s.consts
            .iter()
            .find(|c| c.name == name)
            .map(Declared::Const)
    }

    fn check_unique(&self, s: &Struct, name: &str, loc: Loc) -> Result<(), SchemaError> {
        let first = match Self::declared(s, name) {
            None => return Ok(()),
            Some(Declared::Member(m)) => m.loc,
            Some(Declared::Const(c)) => c.loc,
        };
        Err(self.err_at(
            loc,
            format!(
                "duplicate member name '{name}' in struct '{}' (first declared at line {}, column {})",
                s.name, first.line, first.col
            ),
        ))
    }

    fn parse_member(&mut self, s: &mut Struct) -> Result<(), SchemaError> {
        let first = self.peek();
        let lead_doc = first.doc.clone();
        let (type_name, type_loc) = self.expect_ident("a member type")?;
        let ty = match Primitive::from_lcm_name(&type_name) {
            Some(p) => TypeRef::Primitive(p),
            None if type_name.contains('.') => TypeRef::Struct(type_name.clone()),
            None if self.package.is_empty() => TypeRef::Struct(type_name.clone()),
            None => TypeRef::Struct(format!("{}.{type_name}", self.package)),
        };
        let first_new = s.members.len();
        loop {
            let (name, loc) =
                self.expect_plain_ident(&format!("a member name after type '{type_name}'"))?;
            self.check_unique(s, &name, loc)?;
            let mut dims = Vec::new();
            while self.is_punct('[') {
                if dims.len() == MAX_DIMS {
                    let loc = self.peek().loc;
                    return Err(self.err_at(
                        loc,
                        format!(
                            "member '{name}' has too many array dimensions (at most {MAX_DIMS})"
                        ),
                    ));
                }
                self.bump();
                dims.push(self.parse_dim(s)?);
                self.expect_punct(']', "after array size")?;
            }
            s.members.push(Member {
                name,
                ty: ty.clone(),
                dims,
                doc: lead_doc.clone(),
                loc,
                type_loc,
            });
            if self.is_punct(',') {
                self.bump();
                continue;
            }
            let after = if s.members.last().is_some_and(|m| !m.dims.is_empty()) {
                "after array dimension"
            } else {
                "after member name"
            };
            let semi = self.expect_punct(';', after)?;
            if let Some(trailing) = semi.trailing.clone() {
                for m in &mut s.members[first_new..] {
                    append_doc(&mut m.doc, &trailing);
                }
            }
            return Ok(());
        }
    }

    fn parse_dim(&mut self, s: &Struct) -> Result<Dim, SchemaError> {
        let t = self.peek();
        let loc = t.loc;
        let dim = match &t.tok {
            Tok::Number(text) => {
                let value = match check_int(text) {
                    Ok(v) => v,
                    Err(IntError::LeadingZero) => {
                        return Err(self.err_at(
                            loc,
                            format!(
                                "array size '{text}' has a leading zero (octal in C, decimal \
                                 elsewhere): write it without the zero or in hex"
                            ),
                        ));
                    }
                    Err(IntError::TooLarge) => {
                        return Err(self.err_at(
                            loc,
                            format!("array size '{text}' is too large (at most {})", i32::MAX),
                        ));
                    }
                    Err(IntError::NotInteger) => {
                        return Err(self.err_at(
                            loc,
                            format!("expected an integer array size, found '{text}'"),
                        ));
                    }
                };
                if value <= 0 {
                    return Err(self.err_at(loc, format!("array size must be > 0, found '{text}'")));
                }
                if value > i64::from(i32::MAX) {
                    return Err(self.err_at(
                        loc,
                        format!("array size '{text}' is too large (at most {})", i32::MAX),
                    ));
                }
                Dim {
                    mode: DimMode::Const,
                    size_text: text.clone(),
                    const_name: None,
                    loc,
                }
            }
            Tok::Ident(name) => match Self::declared(s, name) {
                Some(Declared::Member(m)) => {
                    if !m.dims.is_empty() {
                        return Err(self.err_at(
                            loc,
                            format!("array dimension '{name}' must not be an array"),
                        ));
                    }
                    if !matches!(m.ty, TypeRef::Primitive(p) if p.is_integer()) {
                        return Err(self.err_at(
                            loc,
                            format!(
                                "array dimension '{name}' must be an integer type (int8_t, \
                                 int16_t, int32_t or int64_t)"
                            ),
                        ));
                    }
                    Dim {
                        mode: DimMode::Var,
                        size_text: name.clone(),
                        const_name: None,
                        loc,
                    }
                }
                Some(Declared::Const(c)) => {
                    let ConstValue::Int(v) = c.value else {
                        return Err(self.err_at(
                            loc,
                            format!(
                                "array dimension '{name}' must be an integer const, not {}",
                                c.ty
                            ),
                        ));
                    };
                    if v <= 0 || v > i64::from(i32::MAX) {
                        return Err(self.err_at(
                            loc,
                            format!(
                                "const array size '{name}' = {} must be in 1..={}",
                                c.value_text,
                                i32::MAX
                            ),
                        ));
                    }
                    // Official lcm-gen hashes the const's value text, not its name.
                    Dim {
                        mode: DimMode::Const,
                        size_text: c.value_text.clone(),
                        const_name: Some(name.clone()),
                        loc,
                    }
                }
                None => {
                    return Err(self.err_at(
                        loc,
                        format!(
                            "unknown array size '{name}': it must be an integer member or const \
                             declared before this array"
                        ),
                    ));
                }
            },
            other => {
                return Err(self.err_at(
                    loc,
                    format!(
                        "expected an array size (integer, member name or const name), found {other}"
                    ),
                ));
            }
        };
        self.bump();
        Ok(dim)
    }

    fn parse_const(&mut self, s: &mut Struct) -> Result<(), SchemaError> {
        let kw = self.bump();
        let lead_doc = kw.doc.clone();
        let (type_name, type_loc) = self.expect_ident("a const type after 'const'")?;
        let ty = match Primitive::from_lcm_name(&type_name) {
            Some(p) if p.is_const_type() => p,
            _ => {
                return Err(self.err_at(
                    type_loc,
                    format!(
                        "invalid const type '{type_name}': consts must be int8_t, int16_t, \
                         int32_t, int64_t, float or double"
                    ),
                ));
            }
        };
        let first_new = s.consts.len();
        loop {
            let (name, loc) = self.expect_plain_ident("a const name")?;
            self.check_unique(s, &name, loc)?;
            self.expect_punct('=', "after const name")?;
            let t = self.peek();
            let Tok::Number(text) = &t.tok else {
                return Err(self.err_at(
                    t.loc,
                    format!(
                        "expected a numeric value for const '{name}', found {}",
                        t.tok
                    ),
                ));
            };
            let value = self.const_value(ty, &name, text, t.loc)?;
            let value_text = text.clone();
            self.bump();
            s.consts.push(Const {
                name,
                ty,
                value_text,
                value,
                doc: lead_doc.clone(),
                loc,
            });
            if self.is_punct(',') {
                self.bump();
                continue;
            }
            let semi = self.expect_punct(';', "after const value")?;
            if let Some(trailing) = semi.trailing.clone() {
                for c in &mut s.consts[first_new..] {
                    append_doc(&mut c.doc, &trailing);
                }
            }
            return Ok(());
        }
    }

    fn const_value(
        &self,
        ty: Primitive,
        name: &str,
        text: &str,
        loc: Loc,
    ) -> Result<ConstValue, SchemaError> {
        if ty.is_integer() {
            let (lo, hi) = match ty {
                Primitive::Int8 => (i64::from(i8::MIN), i64::from(i8::MAX)),
                Primitive::Int16 => (i64::from(i16::MIN), i64::from(i16::MAX)),
                Primitive::Int32 => (i64::from(i32::MIN), i64::from(i32::MAX)),
                _ => (i64::MIN, i64::MAX),
            };
            let range_err = || {
                self.err_at(
                    loc,
                    format!(
                        "value '{text}' of const '{name}' is out of range for {ty} ({lo}..={hi})"
                    ),
                )
            };
            return match check_int(text) {
                Ok(v) if (lo..=hi).contains(&v) => Ok(ConstValue::Int(v)),
                Ok(_) | Err(IntError::TooLarge) => Err(range_err()),
                Err(IntError::LeadingZero) => Err(self.err_at(
                    loc,
                    format!(
                        "value '{text}' of const '{name}' has a leading zero (octal in C, decimal \
                         elsewhere): write it without the zero or in hex"
                    ),
                )),
                Err(IntError::NotInteger) => Err(self.err_at(
                    loc,
                    format!("expected an integer value for {ty} const '{name}', found '{text}'"),
                )),
            };
        }
        let Some(v) = parse_float(text) else {
            return Err(self.err_at(
                loc,
                format!("expected a floating-point value for {ty} const '{name}', found '{text}'"),
            ));
        };
        let finite = match ty {
            Primitive::Float => (v as f32).is_finite(),
            _ => v.is_finite(),
        };
        if !finite {
            return Err(self.err_at(
                loc,
                format!("value '{text}' of const '{name}' is out of range for {ty}"),
            ));
        }
        Ok(ConstValue::Float(v))
    }
}
