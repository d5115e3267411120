"""The digital twin: realistic RGB-D captures of skin parts rendered with ground truth."""
