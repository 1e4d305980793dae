//! The payload bytes as they are: a checked view of the wire's `#[repr(C)]` payloads as `&[u8]`
//! and back, through [`bytemuck`], with no field-by-field serialisation.
//!
//! The wire types cannot derive `Pod` here (foreign trait, foreign type), so each one is wrapped
//! in the local `#[repr(transparent)]` [`Wire<T>`], which is `Pod` only for the payloads listed in
//! `wire_pod!`. For each of them a compile-time check compares the compiler's size and alignment
//! with the wire's documented field table ([`wire::payload::PAYLOADS`]): the struct's size
//! must equal the sum of its documented field sizes, i.e. it has no padding byte (the wire's own
//! layout test checks that the documented fields tile the struct in order).

use bytemuck::{Pod, TransparentWrapper, Zeroable};
use wire::payload::{
    Detection, EmulatorStatus, Estimate, RadarSample, ScanHeader, TrackEntry, TrackListHeader,
    TruthSample, TruthScanHeader, TruthVehicle, PAYLOADS,
};

/// A wire payload seen as plain bytes (see the module docs for when it is `Pod`).
#[derive(Debug, Clone, Copy)]
#[repr(transparent)]
pub struct Wire<T>(pub T);

// SAFETY: `Wire<T>` is `#[repr(transparent)]` over `T`, so it has exactly T's layout.
unsafe impl<T> TransparentWrapper<T> for Wire<T> {}

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// `(documented size, documented alignment, sum of documented field sizes)` of `type_name`;
/// `(0, 0, 1)` if the wire does not document it (which fails every check below).
pub const fn documented(type_name: &str) -> (usize, usize, usize) {
    let mut i = 0;
    while i < PAYLOADS.len() {
        let p = &PAYLOADS[i];
        if same(p.type_name, type_name) {
            let mut sum = 0;
            let mut j = 0;
            while j < p.fields.len() {
                sum += p.fields[j].size;
                j += 1;
            }
            return (p.size, p.align, sum);
        }
        i += 1;
    }
    (0, 0, 1)
}

/// Makes `Wire<$t>` `Pod` after checking at compile time that `$t` has the documented size and
/// alignment of `$name` and no padding.
macro_rules! wire_pod {
    ($($t:ty => $name:literal),* $(,)?) => {$(
        const _: () = {
            let (size, align, fields) = documented($name);
            assert!(std::mem::size_of::<$t>() == size, concat!($name, ": size differs from the wire's table"));
            assert!(std::mem::align_of::<$t>() == align, concat!($name, ": alignment differs"));
            assert!(fields == size, concat!($name, ": has padding"));
        };
        // SAFETY: the all-zero pattern is valid: every field is an integer, a float or an array of
        // them (no references, no enums, no bool).
        unsafe impl Zeroable for Wire<$t> {}
        // SAFETY: `$t` is `#[repr(C)]`, `Copy`, `'static`, made only of integers, floats and arrays
        // of them (every bit pattern valid), and has no padding (checked above against the wire's
        // field table, whose tiling the wire's layout test checks against the compiler).
        unsafe impl Pod for Wire<$t> {}
    )*};
}

wire_pod! {
    RadarSample => "ycoo.RadarSample.v2",
    TruthSample => "ycoo.TruthSample.v1",
    Estimate => "ycoo.Estimate.v2",
    EmulatorStatus => "ycoo.EmulatorStatus.v2",
    ScanHeader => "ycoo.ScanHeader.v2",
    Detection => "ycoo.Detection.v1",
    TruthScanHeader => "ycoo.TruthScanHeader.v1",
    TruthVehicle => "ycoo.TruthVehicle.v1",
    TrackListHeader => "ycoo.TrackListHeader.v2",
    TrackEntry => "ycoo.TrackEntry.v1",
}

/// The bytes of one payload (no copy).
pub fn bytes_of<T>(value: &T) -> &[u8]
where
    Wire<T>: Pod,
{
    bytemuck::bytes_of(Wire::wrap_ref(value))
}

/// The bytes of a slice of payloads (no copy).
pub fn slice_bytes<T>(values: &[T]) -> &[u8]
where
    Wire<T>: Pod,
{
    bytemuck::cast_slice(Wire::wrap_slice(values))
}

/// One payload read (copied) from exactly `size_of::<T>()` bytes at any alignment.
pub fn read<T>(bytes: &[u8]) -> Result<T, bytemuck::PodCastError>
where
    Wire<T>: Pod,
{
    bytemuck::try_pod_read_unaligned::<Wire<T>>(bytes).map(|w| w.0)
}

/// The bytes of a radar sample at rest (all zero but `seq`): the tests' payload.
#[cfg(test)]
pub(crate) fn radar_bytes(seq: u64) -> Vec<u8> {
    let r = RadarSample {
        seq,
        ..RadarSample::default()
    };
    bytes_of(&r).to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::payload::{encode_name, RADAR_VALID};

    #[test]
    fn a_payload_round_trips_through_its_bytes_unchanged() {
        let r = RadarSample {
            seq: 42,
            t_sim_s: 0.042,
            publish_ns: 123_456,
            publish_realtime_ns: 1_700_000_000_123_456_789,
            host_id: 0xfeed,
            x_m: 1.25,
            y_m: f64::NAN,
            flags: RADAR_VALID,
            _pad: 0,
        };
        let b = bytes_of(&r);
        assert_eq!(b.len(), std::mem::size_of::<RadarSample>());
        assert_eq!(&b[..8], &42u64.to_ne_bytes());
        // At an odd offset (zenoh buffers have no alignment guarantee).
        let mut shifted = vec![0u8];
        shifted.extend_from_slice(b);
        let back: RadarSample = read(&shifted[1..]).expect("one sample's bytes");
        assert_eq!(bytes_of(&back), b, "bit-identical, NaN included");
        assert!(
            read::<RadarSample>(&shifted).is_err(),
            "wrong length is refused"
        );
    }

    #[test]
    fn every_documented_payload_is_covered_and_a_name_survives() {
        for p in PAYLOADS {
            let (size, align, fields) = documented(p.type_name);
            assert_eq!((size, align), (p.size, p.align));
            assert_eq!(fields, size, "{}", p.type_name);
        }
        assert_eq!(documented("ycoo.Nothing.v1"), (0, 0, 1));
        let mut e: Estimate =
            read(&[0u8; std::mem::size_of::<Estimate>()]).expect("zeroed estimate");
        e.name = encode_name("ekf").expect("name");
        let back: Estimate = read(bytes_of(&e)).expect("estimate");
        assert_eq!(back.name, e.name);
        let items = [
            Detection { x_m: 1.0, y_m: 2.0 },
            Detection { x_m: 3.0, y_m: 4.0 },
        ];
        assert_eq!(slice_bytes(&items).len(), 32);
    }
}
