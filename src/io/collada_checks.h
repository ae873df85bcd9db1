// Consistency checks of a Collada (.dae) document before Assimp reads it. Assimp's Collada
// reader trusts the document: an array whose `count` is missing or not a number, an accessor
// that runs past its array, or a <p> index past its source make it read out of bounds
// (SIGSEGV), and a 64-digit index makes it spin for half a minute before bad_alloc. These
// checks refuse such a document with a message that names the element, in time linear in the
// file's size. Collada 1.4/1.5 (Khronos), the parts Inspire reads: arrays, accessors, the
// <vertices> indirection and the primitive index lists.
#pragma once

#include <string_view>

namespace inspire {

// Throws InputError (one line, without the file name) when `text`, a whole .dae file, is not
// well-formed XML, or has an array (<float_array>, <int_array>, ...) whose `count` is missing,
// not a whole number or more than its values; an <accessor> whose source array is shorter than
// offset + count x stride; a `count`, `stride` or `offset` attribute that is not a whole number
// the file could hold; or a primitive (<triangles>, <polylist>, ...) whose <p>, <v> or <vcount>
// holds a token that is not a whole number, or an index past the source it refers to.
// Reentrant; reads nothing but `text`.
void check_collada(std::string_view text);

}  // namespace inspire
