# TensorBoard event files and the metrics log (issue 16).
