// Smoothing kernels with support 2h (CPU twin: src/kernel.rs, where their sources are given).
// KERNEL selects the shape when the pipeline is built: 0 Wendland C2, 1 cubic spline.
override KERNEL: u32 = 0u;

// The pair terms' regularisation of 1/r^2, eps = REGULARISATION h^2 (CPU twin: src/kernel.rs).
const REGULARISATION: f32 = 0.01;

struct KernelParams {
    // x: h, y: 1/h, z: sigma/h^d (value), w: sigma/h^(d+2) (gradient)
    h: vec4<f32>,
    // x: (2h)^2, y: 1 / W(dx) (for the shifting's tensile correction)
    support: vec4<f32>,
}

// (dW/dr)/r at r: grad_i W_ij = kernel_gradient_factor(r) * (x_i - x_j).
fn kernel_gradient_factor(k: KernelParams, r: f32) -> f32 {
    let q = r * k.h.y;
    if (q >= 2.0) {
        return 0.0;
    }
    if (KERNEL == 0u) {
        let s = 1.0 - 0.5 * q;
        return k.h.w * (-5.0 * s * s * s);
    }
    if (q < 1.0) {
        return k.h.w * (-3.0 + 2.25 * q);
    }
    let s = 2.0 - q;
    return k.h.w * (-0.75 * s * s / q);
}

// W(r).
fn kernel_value(k: KernelParams, r: f32) -> f32 {
    let q = r * k.h.y;
    if (q >= 2.0) {
        return 0.0;
    }
    if (KERNEL == 0u) {
        let s = 1.0 - 0.5 * q;
        let s2 = s * s;
        return k.h.z * s2 * s2 * (2.0 * q + 1.0);
    }
    if (q < 1.0) {
        return k.h.z * (1.0 - 1.5 * q * q + 0.75 * q * q * q);
    }
    let s = 2.0 - q;
    return k.h.z * 0.25 * s * s * s;
}
