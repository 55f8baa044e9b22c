"""Studies built from runs: SS against LS (:mod:`.compare`), the thesis's chapter 4
(:mod:`.report`), EN 50318 (:mod:`.validate`), the SS's accuracy against its cost
(:mod:`.accuracy`), the boundaries' reflection (:mod:`.reflection`)."""
