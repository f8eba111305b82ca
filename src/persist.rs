//! The binary encoding of a run's state, for checkpoints.
//!
//! A state is saved as named sections of little-endian values and
//! length-prefixed arrays, and restored into a simulation rebuilt from the
//! same case: what the case determines (coefficients, grids, matrices) is
//! rebuilt, only what the run changed is stored. Every value is stored bit
//! for bit, so a restored run continues exactly. A section's name is checked
//! on the way in, so a stream that does not match the code that reads it
//! stops at the first section out of place instead of filling the state
//! with garbage.

use crate::contact_state::ContactState;
use crate::geometry::Vec3;
use std::fmt;

/// A stored state that does not fit the simulation it is restored into.
#[derive(Debug, Clone, PartialEq)]
pub struct StateError(pub String);

impl fmt::Display for StateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for StateError {}

/// A value stored as a fixed number of little-endian bytes.
pub trait Plain: Copy {
    /// Bytes per value.
    const SIZE: usize;
    /// Appends the value's bytes.
    fn put(self, out: &mut Vec<u8>);
    /// Reads a value from exactly `SIZE` bytes.
    fn get(bytes: &[u8]) -> Self;
}

macro_rules! plain_number {
    ($($t:ty),*) => {$(
        impl Plain for $t {
            const SIZE: usize = std::mem::size_of::<$t>();
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn get(bytes: &[u8]) -> Self {
                let mut raw = [0u8; std::mem::size_of::<$t>()];
                raw.copy_from_slice(bytes);
                <$t>::from_le_bytes(raw)
            }
        }
    )*};
}
plain_number!(f64, u64, u32, u16, u8, u128);

impl Plain for bool {
    const SIZE: usize = 1;
    fn put(self, out: &mut Vec<u8>) {
        out.push(self as u8);
    }
    fn get(bytes: &[u8]) -> Self {
        bytes[0] != 0
    }
}

impl Plain for Vec3 {
    const SIZE: usize = 24;
    fn put(self, out: &mut Vec<u8>) {
        for c in self.iter() {
            c.put(out);
        }
    }
    fn get(bytes: &[u8]) -> Self {
        Vec3::new(f64::get(&bytes[..8]), f64::get(&bytes[8..16]), f64::get(&bytes[16..24]))
    }
}

impl Plain for ContactState {
    const SIZE: usize = 2 * Vec3::SIZE + 16;
    fn put(self, out: &mut Vec<u8>) {
        self.spring.put(out);
        self.rolling.put(out);
        self.seen.put(out);
        self.contact_root.put(out);
    }
    fn get(bytes: &[u8]) -> Self {
        ContactState {
            spring: <Vec3 as Plain>::get(&bytes[..24]),
            rolling: <Vec3 as Plain>::get(&bytes[24..48]),
            seen: u64::get(&bytes[48..56]),
            contact_root: f64::get(&bytes[56..64]),
        }
    }
}

/// Writes a state.
#[derive(Debug, Default)]
pub struct Encoder {
    bytes: Vec<u8>,
}

impl Encoder {
    /// An empty stream.
    pub fn new() -> Encoder {
        Encoder::default()
    }

    /// The bytes written so far.
    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }

    /// Starts the section `name`.
    pub fn section(&mut self, name: &str) {
        self.str(name);
    }

    /// One value.
    pub fn value<T: Plain>(&mut self, value: T) {
        value.put(&mut self.bytes);
    }

    /// An array, its length first.
    pub fn values<T: Plain>(&mut self, values: &[T]) {
        self.value(values.len() as u64);
        self.bytes.reserve(values.len() * T::SIZE);
        for &v in values {
            v.put(&mut self.bytes);
        }
    }

    /// An optional value (a flag, then the value if there is one).
    pub fn option<T: Plain>(&mut self, value: Option<T>) {
        self.value(value.is_some());
        if let Some(v) = value {
            self.value(v);
        }
    }

    /// A UTF-8 string, its length first.
    pub fn str(&mut self, text: &str) {
        self.values(text.as_bytes());
    }
}

/// Reads a state written by [`Encoder`], in the same order.
#[derive(Debug)]
pub struct Decoder<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Decoder<'a> {
    /// A reader of `bytes`.
    pub fn new(bytes: &'a [u8]) -> Decoder<'a> {
        Decoder { bytes, at: 0 }
    }

    /// Whether every byte has been read.
    pub fn finished(&self) -> bool {
        self.at == self.bytes.len()
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }

    fn take(&mut self, count: usize) -> Result<&'a [u8], StateError> {
        let end = self.at.checked_add(count).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            StateError(format!(
                "the state ends early (at byte {} of {}, {count} more wanted)",
                self.at,
                self.bytes.len()
            ))
        })?;
        let taken = &self.bytes[self.at..end];
        self.at = end;
        Ok(taken)
    }

    /// Expects the section `name` next.
    pub fn section(&mut self, name: &str) -> Result<(), StateError> {
        let found = self.str()?;
        if found != name {
            return Err(StateError(format!("expected the section `{name}`, found `{found}`")));
        }
        Ok(())
    }

    /// One value.
    pub fn value<T: Plain>(&mut self) -> Result<T, StateError> {
        Ok(T::get(self.take(T::SIZE)?))
    }

    /// An array.
    pub fn values<T: Plain>(&mut self) -> Result<Vec<T>, StateError> {
        let count = self.value::<u64>()? as usize;
        let raw = self.take(count.saturating_mul(T::SIZE))?;
        Ok(raw.chunks_exact(T::SIZE).map(T::get).collect())
    }

    /// An array into `target`, which takes its length.
    pub fn values_into<T: Plain>(&mut self, target: &mut Vec<T>) -> Result<(), StateError> {
        *target = self.values()?;
        Ok(())
    }

    /// An array into `target`, whose length (fixed by the case, e.g. a
    /// grid's) it must have; `what` names it in the error.
    pub fn values_exact<T: Plain>(&mut self, target: &mut [T], what: &str) -> Result<(), StateError> {
        let values = self.values::<T>()?;
        if values.len() != target.len() {
            return Err(StateError(format!(
                "the stored {what} has {} entries, this case's {}: the checkpoint is of another case",
                values.len(),
                target.len()
            )));
        }
        target.copy_from_slice(&values);
        Ok(())
    }

    /// An optional value.
    pub fn option<T: Plain>(&mut self) -> Result<Option<T>, StateError> {
        Ok(if self.value::<bool>()? { Some(self.value()?) } else { None })
    }

    /// A UTF-8 string.
    pub fn str(&mut self) -> Result<String, StateError> {
        let raw = self.values::<u8>()?;
        String::from_utf8(raw).map_err(|_| StateError("a stored name is not UTF-8".into()))
    }
}

/// A part of the simulation whose state a checkpoint holds.
pub trait Persist {
    /// Writes the state the run changes.
    fn save(&self, out: &mut Encoder);
    /// Reads it back into a part built from the same case.
    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError>;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every kind of value comes back bit for bit, NaN payloads and signed
    /// zeros included, and a stream read in another order stops at once.
    #[test]
    fn values_round_trip_bit_for_bit() {
        let odd = [f64::NAN, -0.0, f64::INFINITY, f64::MIN_POSITIVE / 3.0, 1.0 / 3.0];
        let state =
            ContactState { spring: Vec3::new(1e-9, -0.0, 3.0), rolling: Vec3::zeros(), seen: 7, contact_root: 0.25 };
        let mut out = Encoder::new();
        out.section("a");
        out.values(&odd);
        out.value(u128::MAX - 5);
        out.option::<f64>(None);
        out.option(Some(2.5f64));
        out.values(&[state]);
        out.values(&[true, false]);
        out.str("été");
        let bytes = out.into_bytes();
        let mut input = Decoder::new(&bytes);
        input.section("a").expect("section");
        let back: Vec<f64> = input.values().expect("floats");
        assert!(back.iter().zip(&odd).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(input.value::<u128>().expect("u128"), u128::MAX - 5);
        assert_eq!(input.option::<f64>().expect("none"), None);
        assert_eq!(input.option::<f64>().expect("some"), Some(2.5));
        assert_eq!(input.values::<ContactState>().expect("states"), vec![state]);
        assert_eq!(input.values::<bool>().expect("flags"), vec![true, false]);
        assert_eq!(input.str().expect("text"), "été");
        assert!(input.finished());

        let mut wrong = Decoder::new(&bytes);
        assert!(wrong.section("b").unwrap_err().0.contains("expected the section `b`, found `a`"));
        let mut short = Decoder::new(&bytes[..bytes.len() - 2]);
        short.section("a").expect("section");
        let _: Vec<f64> = short.values().expect("floats");
        short.value::<u128>().expect("u128");
        short.option::<f64>().expect("none");
        short.option::<f64>().expect("some");
        short.values::<ContactState>().expect("states");
        short.values::<bool>().expect("flags");
        assert!(short.str().unwrap_err().0.contains("ends early"));
    }
}
