//! Place categorization by sparse representation (Carrillo et al., IROS 2014; Wright et al.
//! 2009).
//!
//! The training descriptors of class i form the block `A_i`; the dictionary is
//! `D = [A₁ … A_c I]`, the identity block `I` absorbing whatever no training image explains.
//! A test descriptor b (unit norm) is coded by the lasso (6) `min λ‖α‖₁ + ½‖Dα − b‖₂²`,
//! `α = [x; e]`, normalised `α̂ = α/‖α‖₂`. Decision rules ([`Rule`]):
//!
//! * `sum` (the paper): class score `s_i = Σ_{j∈A_i} x̂_j` (signed), decision `argmax_i s_i`;
//! * `residual` (Wright et al. SRC): `r_i = ‖b − A_i x_i − e‖₂`, decision `argmin_i r_i`
//!   (the reported score is `−r_i`, so larger is better for both rules).
//!
//! **No decision.** The identity block is one more "class": it wins, and the record carries no
//! prediction, when the innovation reconstructs more of b than any class does,
//! `‖e‖₂ > max_i ‖A_i x_i‖₂` (b is better explained as new than as any known kind of place).
//! The ℓ2 energy is used rather than the ℓ1 mass `‖e‖₁` vs `Σ_{j∈A_i}|x_j|`: the innovation is
//! spread over n coordinates, so its ℓ1 mass grows like √n and, measured on scene15 with GIST
//! (n = 512), the ℓ1 comparison abstained on 36–98 % of the test images. The rule is the same
//! for both decision rules and is off by default ([`CategorizeSettings::abstain`]): abstaining
//! can only lower mean class accuracy at a given λ, and the training split's cross-validation
//! prefers deciding on Scene-15 (0.818 against 0.816) and on the synthetic split (1.000 against
//! 0.950); a user who wants "none of these" for an unknown kind of place turns it on.
//! The baseline [`Method::Nn`] decides by the cosine nearest training descriptor (score of a
//! class: its best cosine) and never abstains.
//!
//! **Centring** ([`CategorizeSettings::center`]): descriptors such as GIST and HOG are
//! non-negative and share a large common component, so every pair of images has a high
//! cosine. Subtracting the mean training descriptor (then re-normalising, train and test
//! alike) leaves the part that tells classes apart. Measured on scene15 with GIST it does not
//! pay (mean class accuracy 0.675 centred vs 0.677 raw on a 600-image test subset, and the
//! ℓ2 no-decision rule then abstains more), so it is off by default.
//!
//! **Projection** ([`CategorizeSettings::pca`]): long descriptors (CENTRIST, 7874 values) are
//! projected onto principal axes fitted on the training descriptors in [`Categorizer::new`].
//! **Kernel** ([`CategorizeSettings::kernel`], [`Kernel`]): with [`Kernel::Chi2`] the
//! projection is kernel PCA of the χ² kernel over the histogram parts (CENTRIST), every
//! training descriptor a landmark; `pca` is then its number of coordinates. It is the CLI's
//! default for descriptors with a CENTRIST part (Scene-15's CV: 0.831 against 0.818 linear).
//! **Model selection** ([`select_lambda`], [`select_recipe`]): λ (and the projection size) is
//! chosen by stratified k-fold cross-validation on the training descriptors alone (each fold's
//! model, projection included, is fitted on the other folds), so the test split is used once,
//! for the final number. λ is relative by default, `λ = c·‖[A I]ᵀb‖∞` per test descriptor, so
//! one grid of c fits any descriptor. The whole grid of a held-out descriptor is answered by
//! one descent of the homotopy ([`Categorizer::classify_grid`], `engine::PathCheckpoints`),
//! each λ's record the one a solve at that λ alone gives.

mod kernel;
mod model;
mod selection;

pub use kernel::*;
pub use model::*;
pub use selection::*;
