# expect: study: '../escape' is not a usable name
study: ../escape
heights: [0.76]
poses: [effort]
