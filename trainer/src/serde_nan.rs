//! `#[serde(with = "crate::serde_nan")]` for f64 fields that use NaN for "none" (no critic yet, no
//! BC term): JSON has no NaN and serde_json writes it as `null`, which a plain f64 refuses to read
//! back — so a checkpoint holding such a field could not be resumed. `null` reads back as NaN.

use serde::{Deserialize, Deserializer, Serializer};

pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_nan() {
        s.serialize_none()
    } else {
        s.serialize_f64(*v)
    }
}

pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize)]
    struct Row {
        #[serde(with = "super")]
        x: f64,
    }

    #[test]
    fn nan_round_trips_through_json() {
        let j = serde_json::to_string(&Row { x: f64::NAN }).unwrap();
        assert_eq!(j, r#"{"x":null}"#);
        assert!(serde_json::from_str::<Row>(&j).unwrap().x.is_nan());
        let r: Row = serde_json::from_str(r#"{"x":0.25}"#).unwrap();
        assert_eq!(r.x, 0.25);
    }
}
