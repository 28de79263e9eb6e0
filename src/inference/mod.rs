//! Inference over tasks' sufficient statistics: STL, SCMTL (EM), MCMTL (DP Gibbs), transfer.
