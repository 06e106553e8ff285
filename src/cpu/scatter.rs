//! Stage `scatter`: the third pass of the counting sort. Gives every particle its cell's next free
//! slot (stable: particles keep their relative order within a cell, so the result does not depend on
//! the thread count); stage `gather` then moves the particle arrays into that order.

/// `order[slot]` = index of the particle that goes to `slot`. `next` is scratch of the cell count.
pub fn scatter_order(cell: &[u32], start: &[u32], next: &mut [u32], order: &mut [u32]) {
    next.copy_from_slice(&start[..next.len()]);
    for (i, &c) in cell.iter().enumerate() {
        let slot = &mut next[c as usize];
        order[*slot as usize] = i as u32;
        *slot += 1;
    }
}
