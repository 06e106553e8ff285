// Term `viscosity` (CPU twin and source: src/cpu/terms/viscosity.rs): the u_ij coefficient
// nu phi_ij times Morris's operator (`morris`, terms/morris.wgsl). params.physics.w: nu.
override VISCOSITY: bool = false;

fn viscosity(m: vec2<f32>) -> f32 {
    return params.physics.w * m.y * m.x;
}
