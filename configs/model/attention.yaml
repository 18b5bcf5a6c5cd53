# The proposed encoder: edge-aware attention + DAG messages, all-node attention.
_target_: dualgraph.nn.policy.PolicyConfig
hidden: 64
rounds: 5
layers: 2
heads: 4
encoder: attention
concentration: 20.0
