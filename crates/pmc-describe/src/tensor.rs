//! Tensor helpers shared by the description network, its training and the phase counter.

use crate::DescribeError;
use candle_core::{DType, Tensor, Var};
use std::collections::BTreeMap;

pub(crate) fn me(e: candle_core::Error) -> DescribeError {
    DescribeError::Model(e.to_string())
}

/// Fresh variables holding copies of `params`' values (no shared storage, no autograd history).
pub(crate) fn detached_copy(params: &BTreeMap<String, Var>) -> Result<BTreeMap<String, Var>, DescribeError> {
    params.iter().map(|(k, v)| Ok((k.clone(), Var::from_tensor(&v.as_tensor().copy().map_err(me)?).map_err(me)?))).collect()
}

/// The saved tensor `name` as an f32 variable: present, of `shape`, all values finite (else a
/// one-line error naming the tensor).
pub(crate) fn checked_var(
    tensors: &std::collections::HashMap<String, Tensor>,
    name: &str,
    shape: &[usize],
) -> Result<Var, DescribeError> {
    let t = tensors.get(name).ok_or_else(|| DescribeError::Model(format!("weights lack tensor '{name}'")))?;
    if t.dims() != shape {
        return Err(DescribeError::Model(format!("tensor '{name}' has shape {:?}, expected {shape:?}", t.dims())));
    }
    let t = t.to_dtype(DType::F32).map_err(me)?;
    let vals: Vec<f32> = t.flatten_all().map_err(me)?.to_vec1().map_err(me)?;
    if vals.iter().any(|v| !v.is_finite()) {
        return Err(DescribeError::Model(format!("tensor '{name}' has non-finite values")));
    }
    Var::from_tensor(&t).map_err(me)
}

/// Sum over rows of `logits * grad` (grad treated as a constant): backpropagating it gives
/// `grad` as the gradient of the logits, so an externally computed loss gradient enters autograd.
pub(crate) fn surrogate(logits: &Tensor, grad: &[f64]) -> Result<Tensor, DescribeError> {
    let g: Vec<f32> = grad.iter().map(|&x| x as f32).collect();
    let gt = Tensor::from_vec(g, logits.shape(), logits.device()).map_err(me)?;
    logits.mul(&gt).map_err(me)?.sum_all().map_err(me)
}
