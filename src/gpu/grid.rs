//! The grid as the shaders read it (shaders/common/grid.wgsl; CPU: src/cpu/grid.rs).

use crate::cpu::grid::Grid;
use glam::{UVec4, Vec4};

/// The grid as the shaders read it (shaders/common/grid.wgsl).
#[derive(Clone, Copy, Debug, encase::ShaderType)]
pub struct GridUniform {
    pub lo: Vec4,
    pub length: Vec4,
    pub inv_cell: Vec4,
    pub cells: UVec4,
    /// Particle count, cell count, periodic axes as bits.
    pub counts: UVec4,
}

impl GridUniform {
    /// The same f32 values the CPU twin uses, so both bin every particle into the same cell.
    pub fn new<const D: usize>(grid: &Grid<f32, D>, particles: u32) -> Self {
        let mut u = GridUniform {
            lo: Vec4::ZERO,
            length: Vec4::ONE,
            inv_cell: Vec4::ZERO,
            cells: UVec4::ONE,
            counts: UVec4::new(particles, grid.cell_count() as u32, 0, 0),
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
