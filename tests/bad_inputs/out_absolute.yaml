# expect: must be a relative folder inside the working directory
study: case
heights: [0.76]
poses: [effort]
out: /tmp/elsewhere
