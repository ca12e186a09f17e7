//! Text of the private `__lcm_serde_array` module emitted into generated code that has fixed
//! arrays longer than 32: serde only implements `Serialize`/`Deserialize` for arrays up to 32,
//! so fields that contain one go through `#[serde(with = ...)]` and this module. It walks
//! nested arrays and `Vec`s itself (through its `Elem` trait), so `[[i16; 40]; 2]` or
//! `Vec<[u8; 64]>` work too. Arrays are (de)serialised as tuples, exactly like serde's own
//! small-array impls, so the JSON looks the same whatever the length.

/// The module, at the top level of the generated text; `{struct_impls}` is replaced with the
/// [`struct_impl`]s of every generated struct.
pub const MODULE: &str = r#"/// serde support for fixed arrays longer than 32 (serde stops at 32).
#[allow(dead_code)]
mod __lcm_serde_array {
    use ::core::marker::PhantomData;
    use ::serde::de::{Error as _, SeqAccess, Visitor};
    use ::serde::ser::SerializeTuple as _;
    use ::serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// A value this module can (de)serialise: a leaf serde handles, or an array/Vec of them.
    pub trait Elem: Sized {
        fn ser<S: Serializer>(&self, s: S) -> ::core::result::Result<S::Ok, S::Error>;
        fn de<'de, D: Deserializer<'de>>(d: D) -> ::core::result::Result<Self, D::Error>;
    }

    macro_rules! elem_leaf {
        ($($t:ty),* $(,)?) => {$(
            impl Elem for $t {
                fn ser<S: Serializer>(&self, s: S) -> ::core::result::Result<S::Ok, S::Error> {
                    Serialize::serialize(self, s)
                }
                fn de<'de, D: Deserializer<'de>>(d: D) -> ::core::result::Result<Self, D::Error> {
                    Deserialize::deserialize(d)
                }
            }
        )*};
    }
    elem_leaf!(i8, i16, i32, i64, u8, bool, f32, f64, ::std::string::String);
{struct_impls}
    struct Ser<'a, T>(&'a T);
    impl<T: Elem> Serialize for Ser<'_, T> {
        fn serialize<S: Serializer>(&self, s: S) -> ::core::result::Result<S::Ok, S::Error> {
            self.0.ser(s)
        }
    }

    struct De<T>(T);
    impl<'de, T: Elem> Deserialize<'de> for De<T> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> ::core::result::Result<Self, D::Error> {
            T::de(d).map(De)
        }
    }

    impl<T: Elem> Elem for ::std::vec::Vec<T> {
        fn ser<S: Serializer>(&self, s: S) -> ::core::result::Result<S::Ok, S::Error> {
            s.collect_seq(self.iter().map(Ser))
        }
        fn de<'de, D: Deserializer<'de>>(d: D) -> ::core::result::Result<Self, D::Error> {
            let v = ::std::vec::Vec::<De<T>>::deserialize(d)?;
            Ok(v.into_iter().map(|De(x)| x).collect())
        }
    }

    struct ArrayVisitor<T, const N: usize>(PhantomData<T>);
    impl<'de, T: Elem, const N: usize> Visitor<'de> for ArrayVisitor<T, N> {
        type Value = [T; N];
        fn expecting(&self, f: &mut ::core::fmt::Formatter<'_>) -> ::core::fmt::Result {
            write!(f, "an array of length {N}")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> ::core::result::Result<[T; N], A::Error> {
            // N is fixed by the type, so this allocation is bounded by the schema, not the input.
            let mut items = ::std::vec::Vec::with_capacity(N);
            while items.len() < N {
                match seq.next_element::<De<T>>()? {
                    Some(De(x)) => items.push(x),
                    None => return Err(A::Error::invalid_length(items.len(), &self)),
                }
            }
            items
                .try_into()
                .map_err(|v: ::std::vec::Vec<T>| A::Error::invalid_length(v.len(), &self))
        }
    }

    impl<T: Elem, const N: usize> Elem for [T; N] {
        fn ser<S: Serializer>(&self, s: S) -> ::core::result::Result<S::Ok, S::Error> {
            let mut t = s.serialize_tuple(N)?;
            for x in self {
                t.serialize_element(&Ser(x))?;
            }
            t.end()
        }
        fn de<'de, D: Deserializer<'de>>(d: D) -> ::core::result::Result<Self, D::Error> {
            d.deserialize_tuple(N, ArrayVisitor::<T, N>(PhantomData))
        }
    }

    pub fn serialize<T: Elem, S: Serializer>(v: &T, s: S) -> ::core::result::Result<S::Ok, S::Error> {
        v.ser(s)
    }

    pub fn deserialize<'de, T: Elem, D: Deserializer<'de>>(d: D) -> ::core::result::Result<T, D::Error> {
        T::de(d)
    }
}
"#;

/// One `Elem` impl for a generated struct (which derives serde itself).
pub fn struct_impl(path: &str) -> String {
    format!(
        "    impl Elem for {path} {{
        fn ser<S: Serializer>(&self, s: S) -> ::core::result::Result<S::Ok, S::Error> {{
            Serialize::serialize(self, s)
        }}
        fn de<'de, D: Deserializer<'de>>(d: D) -> ::core::result::Result<Self, D::Error> {{
            Deserialize::deserialize(d)
        }}
    }}
"
    )
}
