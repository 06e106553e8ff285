// The GPU particle layout, one vec4 per quantity (the CPU twin keeps the same numbers in arrays,
// src/cpu/particles.rs):
//   pos:   xyz position, w mass
//   vel:   xyz velocity, w density
//   acc:   xyz acceleration (body force included), w density rate
//   pred:  xyz predicted velocity, w predicted density (what the rates pass evaluates with)
//   kind:  0 fluid, 1 fixed (base), 2 inflow (the source's buffer), 3 a free slot, 4 outlet (the
//          buffer under an open top)
//   scal:  (scenes with buoyancy or a tracer) xy the scalars in record order (buoyancy first),
//          zw their predictions; dscal: xy their rates
// The buffers hold a fixed number of slots (the capacity): removed particles become free slots,
// which the sort moves to the end (a sentinel cell after the grid's) and injection fills.
// The kind codes FLUID, FIXED, INFLOW, FREE, OUTLET come from src/step/layout.rs.
//#include common/layout.wgsl
