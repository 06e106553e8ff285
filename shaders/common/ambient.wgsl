// The ambient's density at rest at height z, rho0 (1 + k (surface - z))^e (CPU twin:
// cpu::ambient::AmbientDensity, whose `power_law` gives the law): law x: k, y: surface, z: e, w: 1 where no
// power is needed (e = 1 or k = 0).
fn ambient_density(z: f32, rho0: f32, law: vec4<f32>) -> f32 {
    let x = law.x * (law.y - z);
    if (law.w != 0.0) {
        return rho0 * (1.0 + x);
    }
    return rho0 * pow(max(1.0 + x, 0.0), law.z);
}
