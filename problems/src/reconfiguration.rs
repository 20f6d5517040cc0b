//! Reconfiguration by path matrix (thesis §7.2, Eq. 7.3–7.5).
//!
//! `T[i][j] = 1` when joint i is on the route from the base to body j. For a serial
//! chain the columns, sorted by how many joints they contain, are nested routes of
//! 1, 2, …, n joints; that order of the bodies is the true chain order (re-ordering
//! T into upper-triangular form, Eq. 7.5). Joint i belongs to body i (diagonal 1).

use std::fmt;

/// A validated path matrix and the chain order it implies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PathMatrix {
    rows: Vec<Vec<u8>>,
    order: Vec<usize>,
}

/// Why a matrix is not the path matrix of a serial chain.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PathMatrixError(pub String);

impl fmt::Display for PathMatrixError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl PathMatrix {
    /// Validate `rows` (rows = joints, columns = bodies) for `modules` modules.
    pub fn new(rows: Vec<Vec<i64>>, modules: usize) -> Result<PathMatrix, PathMatrixError> {
        let n = rows.len();
        if n != modules {
            return Err(PathMatrixError(format!(
                "has {n} rows but the robot has {modules} modules"
            )));
        }
        let mut bits = Vec::with_capacity(n);
        for (i, row) in rows.iter().enumerate() {
            if row.len() != n {
                return Err(PathMatrixError(format!(
                    "is not square: row {} has {} entries, expected {n}",
                    i + 1,
                    row.len()
                )));
            }
            let mut out = Vec::with_capacity(n);
            for (j, &v) in row.iter().enumerate() {
                if v != 0 && v != 1 {
                    return Err(PathMatrixError(format!(
                        "entry ({}, {}) is {v}, not 0 or 1",
                        i + 1,
                        j + 1
                    )));
                }
                out.push(v as u8);
            }
            bits.push(out);
        }
        for (i, row) in bits.iter().enumerate() {
            if row[i] != 1 {
                return Err(PathMatrixError(format!(
                    "diagonal entry ({0}, {0}) is 0: joint {0} must move its own body {0}",
                    i + 1
                )));
            }
        }
        let column = |j: usize| -> Vec<usize> { (0..n).filter(|&i| bits[i][j] == 1).collect() };
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&j| column(j).len());
        for (k, &body) in order.iter().enumerate() {
            let route = column(body);
            if route.len() != k + 1 {
                return Err(PathMatrixError(format!(
                    "is not a serial chain: no body has a route of exactly {} joint(s) (body {} has {})",
                    k + 1,
                    body + 1,
                    route.len()
                )));
            }
            if k > 0 {
                let previous = column(order[k - 1]);
                if !previous.iter().all(|i| route.contains(i)) {
                    return Err(PathMatrixError(format!(
                        "is not a serial chain: the route to body {} does not contain the route to body {}",
                        body + 1,
                        order[k - 1] + 1
                    )));
                }
            }
        }
        Ok(PathMatrix { rows: bits, order })
    }

    /// Body (module) indices, 0-based, in chain order from the base.
    pub fn chain_order(&self) -> &[usize] {
        &self.order
    }

    /// The matrix as given (rows = joints).
    pub fn rows(&self) -> &[Vec<u8>] {
        &self.rows
    }

    /// The matrix re-ordered to upper-triangular form (Eq. 7.5): rows and columns
    /// permuted by the chain order.
    pub fn upper_triangular(&self) -> Vec<Vec<u8>> {
        self.order
            .iter()
            .map(|&i| self.order.iter().map(|&j| self.rows[i][j]).collect())
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_7_3_and_7_4_give_the_thesis_orders() {
        let original = PathMatrix::new(vec![vec![1, 1, 1], vec![0, 1, 1], vec![0, 0, 1]], 3).unwrap();
        assert_eq!(original.chain_order(), &[0, 1, 2]);
        let reconfigured = PathMatrix::new(vec![vec![1, 0, 0], vec![1, 1, 1], vec![1, 0, 1]], 3).unwrap();
        assert_eq!(reconfigured.chain_order(), &[1, 2, 0]);
        // Eq. 7.5: upper triangular of ones.
        assert_eq!(
            reconfigured.upper_triangular(),
            vec![vec![1, 1, 1], vec![0, 1, 1], vec![0, 0, 1]]
        );
    }

    #[test]
    fn malformed_matrices_say_why() {
        let err = |rows: Vec<Vec<i64>>, n| PathMatrix::new(rows, n).unwrap_err().0;
        assert!(err(vec![vec![1, 0], vec![1, 1]], 3).contains("2 rows"));
        assert!(err(vec![vec![1, 0, 0], vec![1, 1], vec![1, 0, 1]], 3).contains("not square"));
        assert!(err(vec![vec![1, 0, 2], vec![0, 1, 0], vec![0, 0, 1]], 3).contains("not 0 or 1"));
        assert!(err(vec![vec![0, 1], vec![0, 1]], 2).contains("diagonal"));
        // Two bodies on one joint each: a tree, not a chain.
        assert!(err(vec![vec![1, 0, 0], vec![0, 1, 0], vec![1, 1, 1]], 3).contains("serial chain"));
        // Routes of 1, 2, 3 joints that are not nested.
        assert!(err(vec![vec![1, 0, 1], vec![0, 1, 1], vec![0, 1, 1]], 3).contains("serial chain"));
    }
}
