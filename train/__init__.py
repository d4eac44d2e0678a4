"""Learning: the labelled affordance dataset (:mod:`train.dataset`) and fitting the SVM
affordance classifiers with the paper's Table II report (:mod:`train.fit_svm`)."""

import pile_task as _pile_task  # noqa: E402,F401  (one BLAS thread before numpy loads: see pile_task/__init__.py)
