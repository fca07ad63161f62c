# expect: is a folder, not a study file
suite: case
studies: [.]
