"""The training recipe: how detector weights are made from the twin (cutouts, mining, the
verifier, thresholds). Above synth and detect, below the pipeline, which runs it."""
