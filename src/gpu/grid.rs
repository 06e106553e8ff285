//! The grid as the shaders read it (shaders/common/grid.wgsl; CPU: src/cpu/grid.rs).

use crate::cpu::grid::Grid;
use glam::{IVec4, UVec4, Vec4};

/// The grid as the shaders read it (shaders/common/grid.wgsl).
#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub struct GridUniform {
    pub lo: Vec4,
    pub length: Vec4,
    pub inv_cell: Vec4,
    pub cells: UVec4,
    /// Particle count, cell count, periodic axes as bits, the last axis.
    pub counts: UVec4,
    /// On one rank of several: the first layer of its window, the whole grid's layers, the window's
    /// layers below the rank's own, 1 (shaders/common/grid.wgsl); zero on one rank.
    pub window: IVec4,
}

impl GridUniform {
    /// The same f32 values the CPU twin uses, so both bin every particle into the same cell. A
    /// windowed grid (one rank of several) stores its cells with the rank's own layers first: `below`
    /// is how many of the window's layers lie under them.
    pub fn new<const D: usize>(grid: &Grid<f32, D>, particles: u32, below: usize) -> Self {
        let window = grid.window.map_or(IVec4::ZERO, |w| IVec4::new(w.first as i32, w.layers as i32, below as i32, 1));
        let mut u = GridUniform {
            lo: Vec4::ZERO,
            length: Vec4::ONE,
            inv_cell: Vec4::ZERO,
            cells: UVec4::ONE,
            counts: UVec4::new(particles, grid.cell_count() as u32, 0, (D - 1) as u32),
            window,
        };
        for k in 0..D {
            u.lo[k] = grid.lo[k];
            u.length[k] = grid.length[k];
            u.inv_cell[k] = grid.inv_cell[k];
            u.cells[k] = grid.cells[k] as u32;
            if grid.periodic[k] {
                u.counts[2] |= 1 << k;
            }
        }
        u
    }
}
