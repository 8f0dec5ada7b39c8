//! Runtime selection of AVX2 builds of numeric kernels, shared by the crates that have them.

/// Defines `$name`, which runs the `#[inline(always)]` function `$body` (same arguments and
/// result) compiled for AVX2 where the CPU has it, else as built: its loops then use wider
/// registers. Rust never fuses a multiply and an add, so a body whose sums keep their order gives
/// the same bits either way.
#[macro_export]
macro_rules! avx2_dispatch {
    ($(#[$m:meta])* $vis:vis fn $name:ident / $avx:ident = $body:ident ($($a:ident: $t:ty),*) -> $r:ty) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx($($a: $t),*) -> $r {
            $body($($a),*)
        }
        $(#[$m])*
        $vis fn $name($($a: $t),*) -> $r {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2 (checked just above), the only requirement of
                // the target feature.
                return unsafe { $avx($($a),*) };
            }
            $body($($a),*)
        }
    };
}
