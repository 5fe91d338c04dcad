/*
 * tc_assert.h - assertions the unit tests need beyond cmocka 1.1.5's: assert_near compares
 * doubles (cmocka's assert_float_equal casts its arguments to float, which keeps 7 digits and,
 * being a macro, casts only the first operand of an expression).
 */
#ifndef TC_TEST_ASSERT_H
#define TC_TEST_ASSERT_H

#include <math.h>

#define assert_near(a, b, eps)                                                                 \
	do {                                                                                   \
		double a_ = (a), b_ = (b), e_ = (eps);                                         \
		if (!(fabs(a_ - b_) <= e_))                                                    \
			fail_msg("%s = %.17g, expected %.17g (within %g)", #a, a_, b_, e_);    \
	} while (0)

#endif
