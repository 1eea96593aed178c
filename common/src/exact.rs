//! Fixed-length arrays read strictly from the scenario file. serde reads `[T; 3]` as a tuple
//! of three and the TOML deserializer does not complain about elements left over, so
//! `size = [4, 4, 4, 99]` would silently lose the 99. These read a list and refuse any other
//! length, naming the length found (the caller's error names the key and line).

use serde::de::{Deserialize, Deserializer, Error};

fn exact<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(list: Vec<T>) -> Result<[T; N], D::Error> {
    let len = list.len();
    list.try_into().map_err(|_| D::Error::custom(format!("expected a list of {N} numbers, found {len}")))
}

/// `[T; N]`, exactly N elements.
pub fn array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(d: D) -> Result<[T; N], D::Error> {
    exact::<D, T, N>(Vec::deserialize(d)?)
}

/// `Option<[T; N]>`, exactly N elements when present (use with `#[serde(default)]`).
pub fn option_array<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(
    d: D,
) -> Result<Option<[T; N]>, D::Error> {
    Option::<Vec<T>>::deserialize(d)?.map(exact::<D, T, N>).transpose()
}

/// `[[f64; 3]; 3]`: exactly three rows of three numbers.
pub fn matrix3<'de, D: Deserializer<'de>>(d: D) -> Result<[[f64; 3]; 3], D::Error> {
    let rows: Vec<[f64; 3]> =
        Vec::<Vec<f64>>::deserialize(d)?.into_iter().map(exact::<D, f64, 3>).collect::<Result<_, _>>()?;
    let len = rows.len();
    rows.try_into().map_err(|_| D::Error::custom(format!("expected 3 rows of 3 numbers, found {len} rows")))
}
